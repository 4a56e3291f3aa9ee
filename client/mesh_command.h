// `mmt mesh`: label volume in; interface surface, region surfaces, volume mesh, report out.
#ifndef MMT_CLIENT_MESH_COMMAND_H_
#define MMT_CLIENT_MESH_COMMAND_H_

#include <optional>
#include <string>
#include <vector>

namespace mmt {

struct MeshCommandOptions {
  std::string input;
  std::string surface;            // interface mesh path (.vtu, .vtk, .ply, .msh), or empty
  std::string region_surfaces;    // directory for one closed surface per region, or empty
  std::string region_format = "stl";
  std::string volume;             // volume mesh path (.vtu, .msh, .mesh, .node/.ele, mmc:P)
  bool pure_tets = false;         // volume in tetrahedra only
  std::string report;             // JSON report path, or empty
  int threads = 0;                // 0: all cores
  std::string exclude = "0";      // labels left out of the volume mesh, or "none"
  int downsample = 1;
  std::string crop;               // "x0:x1,y0:y1,z0:z1", or empty
  bool binary = false;            // binary Gmsh output
  int smooth = 0;                 // smoothing iterations before simplification
  std::string smooth_method = "sinc";
  double pass_band = 0;           // sinc; 0: chosen from the iterations
  double max_move = 0;            // mm; 0: one voxel; negative: no limit
  double lambda = 0.5, mu = -0.53;
  int smooth_after = 0;           // iterations on each simplified surface
  std::string simplify;           // kept fractions and/or triangle counts "0.5,0.2,50000t", or empty
  int64_t target_triangles = 0;   // one more level of this many triangles; 0: none
  double max_error = 0.0;         // mm; 0: no bound
  double min_angle = 5.0;         // degrees
  double max_distance = 0.0;      // mm; 0: half the smallest voxel spacing
  bool quiet = false;             // no summary on stdout
  // Finite-element volume meshes (TetGen on each surface level), or empty.
  std::string fe_volume;          // .vtu, .msh, .mesh, .node/.ele, mmc:P; one per level
  double fe_max_edge = 0.0;       // mm; 0: no bound
  double fe_quality = 1.5;        // largest radius-edge ratio of interior tetrahedra
  std::string preview;            // PNG of the meshes made, or empty
  std::string preview_cut;        // x, y, z or empty
  std::string preview_size = "1200x800";  // WIDTHxHEIGHT pixels
  // Remote meshing on an mmt-server (empty: in this process).
  // host:port; several, comma-separated: the volume is split among them (scale-out).
  std::string server;
  bool scale_out = false;         // split among every address of the one --server name
  double deadline = 0;            // seconds for the whole run; 0: none
  int retries = 4;                // on UNAVAILABLE, or RESOURCE_EXHAUSTED from a full server
  std::string codec = "zstd";     // of the uploaded slices: none, deflate, zstd
  int chunk_kib = 1024;           // largest response message, KiB
  std::string mesh_encoding = "compact";  // of the response's mesh blocks: compact, plain
  bool tls = false;               // TLS to the server
  std::string tls_ca, tls_cert, tls_key;  // PEM paths: the server's CA; a client certificate
  std::string token_file;         // a file holding the bearer token (else $MMT_TOKEN)
};

// Runs the command; returns the process exit code (0 success, 1 failure with a one-line error
// on stderr). Files are written completely or not at all.
int RunMeshCommand(const MeshCommandOptions& options);

}  // namespace mmt

#endif  // MMT_CLIENT_MESH_COMMAND_H_
