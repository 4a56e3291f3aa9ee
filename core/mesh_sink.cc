#include "core/mesh_sink.h"

#include <algorithm>
#include <atomic>
#include <thread>

namespace mmt {

void SurfaceChunk::Clear() {
  grid.clear();
  triangles.clear();
  labels.clear();
  global_id.clear();
  new_vertices.clear();
}

absl::Status InterfaceMeshBuilder::OnSurfaceChunk(SurfaceChunk chunk) {
  chunks_.push_back(std::move(chunk));
  return absl::OkStatus();
}

InterfaceMesh InterfaceMeshBuilder::Build(const GridTransform& transform, int threads) {
  InterfaceMesh mesh;
  size_t vertices = 0, triangles = 0;
  if (!chunks_.empty()) {
    const SurfaceChunk& last = chunks_.back();
    vertices = last.first_vertex + last.new_vertices.size();
    triangles = last.first_triangle + last.triangles.size();
  }
  mesh.grid.resize(vertices);
  mesh.positions.resize(vertices);
  mesh.triangles.resize(triangles);
  mesh.labels.resize(triangles);
  // Chunks are claimed one at a time; each writes its own disjoint ranges.
  std::atomic<size_t> next{0};
  auto work = [&] {
    for (size_t c = next++; c < chunks_.size(); c = next++) {
      SurfaceChunk& chunk = chunks_[c];
      for (size_t n = 0; n < chunk.new_vertices.size(); ++n) {
        const int32_t v = chunk.new_vertices[n];
        mesh.grid[chunk.first_vertex + n] = chunk.grid[v];
        mesh.positions[chunk.first_vertex + n] = transform(chunk.grid[v]);
      }
      for (size_t t = 0; t < chunk.triangles.size(); ++t) {
        mesh.triangles[chunk.first_triangle + t] = chunk.GlobalTriangle(t);
      }
      std::copy(chunk.labels.begin(), chunk.labels.end(),
                mesh.labels.begin() + chunk.first_triangle);
      chunk = SurfaceChunk();  // release as we go
    }
  };
  std::vector<std::thread> helpers;
  for (int t = 1; t < threads; ++t) helpers.emplace_back(work);
  work();
  for (std::thread& h : helpers) h.join();
  chunks_.clear();
  return mesh;
}

}  // namespace mmt
