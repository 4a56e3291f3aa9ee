#include "core/io/gmsh_writer.h"

#include <algorithm>
#include <limits>

#include "absl/strings/str_format.h"
#include "core/io/atomic_file.h"
#include "core/io/output_file.h"

namespace mmt {
namespace {

// Writes ASCII numbers separated by spaces, or little-endian binary values of Gmsh's types
// (int: 4 bytes, size_t: 8 bytes, double: 8 bytes).
class GmshOut {
 public:
  GmshOut(OutputFile* out, bool binary) : out_(out), binary_(binary) {}
  void Int(int32_t v) { binary_ ? out_->Little(v) : Ascii(v); }
  void Size(uint64_t v) { binary_ ? out_->Little(v) : Ascii(static_cast<int64_t>(v)); }
  void Double(double v) {
    if (binary_) {
      out_->Little(v);
    } else {
      Sep();
      out_->Number(v);
    }
  }
  void EndLine() {
    if (!binary_) out_->Text("\n");
    first_ = true;
  }
  void Section(const char* name) {
    if (binary_) out_->Text("\n");
    out_->Text(absl::StrFormat("$End%s\n", name));
  }

 private:
  void Sep() {
    if (!first_) out_->Text(" ");
    first_ = false;
  }
  void Ascii(int64_t v) {
    Sep();
    out_->Number(v);
  }
  OutputFile* out_;
  bool binary_;
  bool first_ = true;
};

}  // namespace

absl::Status WriteGmsh(const std::string& path, const GmshMesh& mesh, bool binary) {
  return WriteFileAtomically(path, [&](const std::string& temp) -> absl::Status {
    OutputFile out;
    if (absl::Status s = out.Open(temp); !s.ok()) return s;
    GmshOut g(&out, binary);
    out.Text(binary ? "$MeshFormat\n4.1 1 8\n" : "$MeshFormat\n4.1 0 8\n");
    if (binary) out.Little<int32_t>(1);
    g.Section("MeshFormat");

    out.Text(absl::StrFormat("$PhysicalNames\n%d\n", mesh.entities.size()));
    for (const GmshEntity& e : mesh.entities) {
      out.Text(absl::StrFormat("%d %d \"%s\"\n", e.dim, e.physical_tag, e.physical_name));
    }
    out.Text("$EndPhysicalNames\n");

    // Bounding box per entity from its elements.
    struct Box {
      Vec3 lo, hi;
    };
    const double inf = std::numeric_limits<double>::infinity();
    std::vector<Box> boxes(mesh.entities.size(), Box{{inf, inf, inf}, {-inf, -inf, -inf}});
    auto entity_index = [&](int dim, int tag) {
      for (size_t e = 0; e < mesh.entities.size(); ++e) {
        if (mesh.entities[e].dim == dim && mesh.entities[e].tag == tag) return e;
      }
      return mesh.entities.size();
    };
    for (const GmshElementBlock& b : mesh.blocks) {
      const size_t e = entity_index(b.entity_dim, b.entity_tag);
      if (e == mesh.entities.size()) continue;
      for (int32_t n : b.nodes) {
        for (int a = 0; a < 3; ++a) {
          boxes[e].lo[a] = std::min(boxes[e].lo[a], mesh.nodes[n][a]);
          boxes[e].hi[a] = std::max(boxes[e].hi[a], mesh.nodes[n][a]);
        }
      }
    }
    size_t count[4] = {0, 0, 0, 0};
    for (const GmshEntity& e : mesh.entities) ++count[e.dim];
    out.Text("$Entities\n");
    for (size_t c : count) g.Size(c);
    g.EndLine();
    for (int dim = 2; dim <= 3; ++dim) {
      for (size_t e = 0; e < mesh.entities.size(); ++e) {
        const GmshEntity& ent = mesh.entities[e];
        if (ent.dim != dim) continue;
        g.Int(ent.tag);
        for (int a = 0; a < 3; ++a) g.Double(boxes[e].lo[a] == inf ? 0.0 : boxes[e].lo[a]);
        for (int a = 0; a < 3; ++a) g.Double(boxes[e].hi[a] == -inf ? 0.0 : boxes[e].hi[a]);
        g.Size(1);
        g.Int(ent.physical_tag);
        g.Size(0);  // bounding entities
        g.EndLine();
      }
    }
    g.Section("Entities");

    int node_dim = 0, node_tag = 0;
    for (const GmshEntity& e : mesh.entities) {
      if (e.dim > node_dim) {
        node_dim = e.dim;
        node_tag = e.tag;
      }
    }
    const size_t nn = mesh.nodes.size();
    out.Text("$Nodes\n");
    g.Size(nn > 0 ? 1 : 0);
    g.Size(nn);
    g.Size(nn > 0 ? 1 : 0);
    g.Size(nn);
    g.EndLine();
    if (nn > 0) {
      g.Int(node_dim);
      g.Int(node_tag);
      g.Int(0);
      g.Size(nn);
      g.EndLine();
      for (size_t n = 0; n < nn; ++n) {
        g.Size(n + 1);
        g.EndLine();
      }
      for (const Vec3& p : mesh.nodes) {
        g.Double(p[0]);
        g.Double(p[1]);
        g.Double(p[2]);
        g.EndLine();
      }
    }
    g.Section("Nodes");

    size_t elements = 0;
    for (const GmshElementBlock& b : mesh.blocks) elements += b.nodes.size() / b.nodes_per_element;
    out.Text("$Elements\n");
    g.Size(mesh.blocks.size());
    g.Size(elements);
    g.Size(elements > 0 ? 1 : 0);
    g.Size(elements);
    g.EndLine();
    uint64_t tag = 1;
    for (const GmshElementBlock& b : mesh.blocks) {
      const size_t n = b.nodes.size() / b.nodes_per_element;
      g.Int(b.entity_dim);
      g.Int(b.entity_tag);
      g.Int(b.element_type);
      g.Size(n);
      g.EndLine();
      for (size_t e = 0; e < n; ++e) {
        g.Size(tag++);
        for (int k = 0; k < b.nodes_per_element; ++k) {
          g.Size(static_cast<uint64_t>(b.nodes[e * b.nodes_per_element + k]) + 1);
        }
        g.EndLine();
      }
    }
    g.Section("Elements");
    return out.Close();
  });
}

}  // namespace mmt
