#include "core/mesh_sink.h"

#include "core/plane_ranks.h"

#include <algorithm>

namespace mmt {
namespace {

// Order-independent hash of a key set (sum of mixed keys).
uint64_t Mix(uint64_t x) {
  x ^= x >> 33;
  x *= 0xff51afd7ed558ccdULL;
  x ^= x >> 33;
  x *= 0xc4ceb9fe1a85ec53ULL;
  return x ^ (x >> 33);
}

}  // namespace

void SurfaceChunk::Finalize(size_t plane_keys) {
  PlaneRanks ranks;
  key_scratch.resize(top.size());
  for (size_t i = 0; i < top.size(); ++i) key_scratch[i] = top[i].key;
  ranks.Build(key_scratch, plane_keys);
  top_rank.resize(top.size());
  sort_scratch.resize(top.size());
  for (size_t i = 0; i < top.size(); ++i) {
    top_rank[i] = ranks.Rank(top[i].key);
    sort_scratch[top_rank[i]] = top[i];
  }
  top.swap(sort_scratch);
  ranks.Build(std::span<const uint32_t>(bottom_keys.data(), bottom_keys.size()), plane_keys);
  bottom_rank.resize(bottom_keys.size());
  for (size_t i = 0; i < bottom_keys.size(); ++i) bottom_rank[i] = ranks.Rank(bottom_keys[i]);
  top_hash = bottom_hash = 0;
  for (const PlaneVertex& p : top) top_hash += Mix(p.key);
  for (uint32_t key : bottom_keys) bottom_hash += Mix(key);
}

void SurfaceChunk::Clear() {
  owned.clear();
  top.clear();
  top_rank.clear();
  bottom_keys.clear();
  bottom_rank.clear();
  triangles.clear();
  labels.clear();
  top_hash = bottom_hash = 0;
}

absl::Status InterfaceMeshBuilder::OnSurfaceChunk(const SurfaceChunk& chunk) {
  for (size_t n = 0; n < chunk.num_new_vertices(); ++n) {
    const GridPoint& g = chunk.NewVertex(n);
    mesh_.grid.push_back(g);
    mesh_.positions.push_back(transform_(g));
  }
  for (size_t t = 0; t < chunk.triangles.size(); ++t) {
    mesh_.triangles.push_back(chunk.GlobalTriangle(t));
  }
  mesh_.labels.insert(mesh_.labels.end(), chunk.labels.begin(), chunk.labels.end());
  return absl::OkStatus();
}

}  // namespace mmt
