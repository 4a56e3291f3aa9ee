#include "core/sweep/mesh_sink.h"

#include <algorithm>

#include "core/sweep/plane_ranks.h"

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

template <typename T>
void Append(Buffer<T>* to, const Buffer<T>& from) {
  to->insert(to->end(), from.begin(), from.end());
}

template <size_t N>
void AppendGlobal(Buffer<std::array<int32_t, N>>* to, const Buffer<std::array<int32_t, N>>& from,
                  const SlabVertices& v) {
  for (const auto& refs : from) to->push_back(v.Global(refs));
}

void AppendVertices(const SlabVertices& v, const GridTransform& transform, Buffer<GridPoint>* grid,
                    Buffer<Vec3>* positions) {
  for (size_t n = 0; n < v.num_new(); ++n) {
    grid->push_back(v.New(n));
    positions->push_back(transform(v.New(n)));
  }
}

template <typename... B>
size_t Reserved(const B&... buffers) {
  return ((buffers.capacity() * sizeof(typename B::value_type)) + ...);
}

}  // namespace

size_t SlabVertices::ReservedBytes() const {
  return Reserved(open_bottom, owned, top, top_rank, bottom_keys, bottom_rank, sort_scratch_) +
         key_scratch_.capacity() * sizeof(uint32_t);
}

size_t SurfaceChunk::ReservedBytes() const {
  return vertices.ReservedBytes() + Reserved(triangles, labels);
}

size_t VolumeChunk::ReservedBytes() const {
  return vertices.ReservedBytes() +
         Reserved(tets, tet_regions, pyramids, pyramid_regions, prisms, prism_regions,
                  face_triangles, face_triangle_labels, face_quads, face_quad_labels);
}

void SlabVertices::Finalize(size_t plane_keys) {
  PlaneRanks ranks;
  ResizeScratch(&key_scratch_, top.size());
  for (size_t i = 0; i < top.size(); ++i) key_scratch_[i] = top[i].key;
  ranks.Build(key_scratch_, plane_keys);
  ResizeScratch(&top_rank, top.size());
  ResizeScratch(&sort_scratch_, top.size());
  for (size_t i = 0; i < top.size(); ++i) {
    top_rank[i] = ranks.Rank(top[i].key);
    sort_scratch_[top_rank[i]] = top[i];
  }
  top.swap(sort_scratch_);
  ranks.Build(std::span<const uint32_t>(bottom_keys.data(), bottom_keys.size()), plane_keys);
  ResizeScratch(&bottom_rank, bottom_keys.size());
  for (size_t i = 0; i < bottom_keys.size(); ++i) bottom_rank[i] = ranks.Rank(bottom_keys[i]);
  top_hash = bottom_hash = 0;
  for (const PlaneVertex& p : top) top_hash += Mix(p.key);
  for (uint32_t key : bottom_keys) bottom_hash += Mix(key);
}

void SlabVertices::Clear() {
  open_bottom.clear();
  owned.clear();
  top.clear();
  top_rank.clear();
  bottom_keys.clear();
  bottom_rank.clear();
  top_hash = bottom_hash = 0;
}

void SurfaceChunk::Clear() {
  vertices.Clear();
  triangles.clear();
  labels.clear();
}

void VolumeChunk::Clear() {
  vertices.Clear();
  tets.clear();
  tet_regions.clear();
  pyramids.clear();
  pyramid_regions.clear();
  prisms.clear();
  prism_regions.clear();
  face_triangles.clear();
  face_triangle_labels.clear();
  face_quads.clear();
  face_quad_labels.clear();
}

absl::Status MeshBuilder::OnSurfaceChunk(const SurfaceChunk& chunk) {
  AppendVertices(chunk.vertices, transform_, &surface_.grid, &surface_.positions);
  AppendGlobal(&surface_.triangles, chunk.triangles, chunk.vertices);
  Append(&surface_.labels, chunk.labels);
  return absl::OkStatus();
}

absl::Status MeshBuilder::OnVolumeChunk(const VolumeChunk& chunk) {
  const SlabVertices& v = chunk.vertices;
  AppendVertices(v, transform_, &volume_.grid, &volume_.positions);
  AppendGlobal(&volume_.tets, chunk.tets, v);
  Append(&volume_.tet_regions, chunk.tet_regions);
  AppendGlobal(&volume_.pyramids, chunk.pyramids, v);
  Append(&volume_.pyramid_regions, chunk.pyramid_regions);
  AppendGlobal(&volume_.prisms, chunk.prisms, v);
  Append(&volume_.prism_regions, chunk.prism_regions);
  AppendGlobal(&volume_.face_triangles, chunk.face_triangles, v);
  Append(&volume_.face_triangle_labels, chunk.face_triangle_labels);
  AppendGlobal(&volume_.face_quads, chunk.face_quads, v);
  Append(&volume_.face_quad_labels, chunk.face_quad_labels);
  return absl::OkStatus();
}

}  // namespace mmt
