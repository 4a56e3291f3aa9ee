#include "core/sweep/slab_sweep.h"

#include <algorithm>
#include <type_traits>
#include <atomic>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <utility>
#include <vector>

#include "absl/strings/str_format.h"
#include "core/grid/grid_transform.h"
#include "core/status_macros.h"
#include "core/sweep/slab_extractor.h"
#include "core/sweep/slab_stitcher.h"
#include "core/thread_pool.h"

namespace mmt {

namespace {

// Chunks that grew beyond this (a slab holding a whole box face, say) are freed after use
// rather than kept for the next slab.
constexpr size_t kRecycledChunkBytes = size_t{8} << 20;

struct SlabTask {
  int64_t k = 0;
  SliceRef lower, upper;
  std::unique_ptr<SurfaceChunk> surface;
  std::unique_ptr<VolumeChunk> volume;
  bool reserved_label = false;  // slice k or k+1 holds kOutsideLabel
  bool done = false;
};

}  // namespace

class SlabSweep::Impl {
 public:
  Impl(const VolumeGeometry& g, LabelType type, const SweepOptions& options, MeshSink* sink,
       const ExecutionContext* context)
      : geometry_(g),
        type_(type),
        threads_(options.threads),
        max_in_flight_(options.max_slabs_in_flight > 0 ? options.max_slabs_in_flight
                                                       : 2 * options.threads),
        sink_(sink),
        context_(context),
        options_(options),
        transform_(g),
        first_slice_(options.piece ? options.piece->first_slice : 0),
        end_slice_(options.piece ? options.piece->end_slice : g.dims[2]),
        surface_stitcher_(first_slice_),
        volume_stitcher_(first_slice_) {
    if (threads_ > 1) pool_ = std::make_unique<ThreadPool>(threads_);
  }

  ~Impl() {
    // Let queued tasks drain before their slices and buffers go away.
    pool_.reset();
  }

  absl::Status AddSlice(SliceRef slice) {
    if (!status_.ok()) return status_;
    if (first_slice_ + slices_ == end_slice_) {
      return Fail(absl::InvalidArgumentError(absl::StrFormat(
          "more slices than the %s's %d along z", options_.piece ? "piece" : "volume",
          end_slice_ - first_slice_)));
    }
    if (absl::Status s = context_->CheckContinue(); !s.ok()) return Fail(s);
    const int64_t k = first_slice_ + slices_++;
    if (k > first_slice_) {
      auto task = std::make_unique<SlabTask>();
      task->k = k - 1;
      task->lower = std::move(previous_);
      task->upper = slice;
      TakeChunks(task.get());
      SlabTask* t = task.get();
      {
        std::lock_guard<std::mutex> lock(mu_);
        tasks_.push_back(std::move(task));
      }
      if (pool_ == nullptr) {
        Extract(t);
      } else {
        pool_->Submit([this, t] { Extract(t); });
      }
      // Stitch what is ready; block while too many slabs are in flight.
      if (absl::Status s = Drain(max_in_flight_); !s.ok()) return Fail(s);
    }
    previous_ = std::move(slice);
    return absl::OkStatus();
  }

  absl::Status Finish() {
    if (!status_.ok()) return status_;
    if (first_slice_ + slices_ != end_slice_) {
      return Fail(absl::InvalidArgumentError(absl::StrFormat(
          "%s ended after %d of %d slices", options_.piece ? "piece" : "volume", slices_,
          end_slice_ - first_slice_)));
    }
    if (absl::Status s = Drain(0); !s.ok()) return Fail(s);
    previous_ = {};
    return absl::OkStatus();
  }

 private:
  absl::Status Fail(absl::Status s) {
    if (status_.ok()) status_ = s;
    return status_;
  }

  void Extract(SlabTask* task) {
    std::unique_ptr<SlabExtractor> extractor;
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (!free_extractors_.empty()) {
        extractor = std::move(free_extractors_.back());
        free_extractors_.pop_back();
      }
    }
    if (extractor == nullptr) {
      extractor = std::make_unique<SlabExtractor>(geometry_.dims, type_, transform_.flips(),
                                                  options_.extract);
    }
    if (context_->CheckContinue().ok()) {
      extractor->Extract(task->lower.data, task->upper.data, task->k, task->surface.get(),
                         task->volume.get());
      const bool open_bottom = task->k == first_slice_ && first_slice_ > 0;
      for (SlabVertices* v : {task->surface ? &task->surface->vertices : nullptr,
                              task->volume ? &task->volume->vertices : nullptr}) {
        if (v == nullptr) continue;
        v->Finalize(extractor->plane_keys());
        if (open_bottom) extractor->ListOpenBottom(task->k, v);
      }
      task->reserved_label = HoldsOutsideLabel(task->lower.data) ||
                             (task->k == end_slice_ - 2 && HoldsOutsideLabel(task->upper.data));
    }
    {
      std::lock_guard<std::mutex> lock(mu_);
      free_extractors_.push_back(std::move(extractor));
      task->done = true;
    }
    cv_.notify_all();
  }

  // Whether a slice holds kOutsideLabel (only signed label types can).
  bool HoldsOutsideLabel(const uint8_t* slice) const {
    const int64_t n = geometry_.slice_voxels();
    if (type_ == LabelType::kInt16) {
      const int16_t* p = reinterpret_cast<const int16_t*>(slice);
      return std::find(p, p + n, static_cast<int16_t>(kOutsideLabel)) != p + n;
    }
    if (type_ == LabelType::kInt32) {
      const int32_t* p = reinterpret_cast<const int32_t*>(slice);
      return std::find(p, p + n, kOutsideLabel) != p + n;
    }
    return false;
  }

  // Stitches finished slabs in order until at most `keep` are in flight.
  absl::Status Drain(size_t keep) {
    for (;;) {
      std::unique_ptr<SlabTask> task;
      {
        std::unique_lock<std::mutex> lock(mu_);
        if (tasks_.empty()) return absl::OkStatus();
        if (!tasks_.front()->done) {
          if (tasks_.size() <= keep) return absl::OkStatus();
          cv_.wait(lock, [this] { return tasks_.front()->done; });
        }
        task = std::move(tasks_.front());
        tasks_.pop_front();
      }
      MMT_RETURN_IF_ERROR(context_->CheckContinue());
      if (task->reserved_label) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "label %d is reserved for the outside of the volume (found in slice %d or %d)",
            kOutsideLabel, task->k, task->k + 1));
      }
      if (task->surface) {
        SurfaceChunk& c = *task->surface;
        MMT_RETURN_IF_ERROR(surface_stitcher_.Stitch(task->k, &c.vertices));
        c.first_triangle = triangles_;
        triangles_ += static_cast<int64_t>(c.triangles.size());
        MMT_RETURN_IF_ERROR(sink_->OnSurfaceChunk(c));
      }
      if (task->volume) {
        VolumeChunk& c = *task->volume;
        MMT_RETURN_IF_ERROR(volume_stitcher_.Stitch(task->k, &c.vertices));
        c.first_tet = volume_pieces_.tets;
        c.first_pyramid = volume_pieces_.pyramids;
        c.first_prism = volume_pieces_.prisms;
        c.first_face_triangle = volume_pieces_.face_triangles;
        c.first_face_quad = volume_pieces_.face_quads;
        volume_pieces_.tets += static_cast<int64_t>(c.tets.size());
        volume_pieces_.pyramids += static_cast<int64_t>(c.pyramids.size());
        volume_pieces_.prisms += static_cast<int64_t>(c.prisms.size());
        volume_pieces_.face_triangles += static_cast<int64_t>(c.face_triangles.size());
        volume_pieces_.face_quads += static_cast<int64_t>(c.face_quads.size());
        MMT_RETURN_IF_ERROR(sink_->OnVolumeChunk(c));
      }
      context_->ReportProgress("extract", static_cast<double>(task->k + 1 - first_slice_) /
                                              static_cast<double>(end_slice_ - 1 - first_slice_));
      // Recycled, unless a rare big slab (a box face, say) made them large: their memory
      // would stay held for the rest of the sweep.
      std::lock_guard<std::mutex> lock(mu_);
      if (task->surface && task->surface->ReservedBytes() <= kRecycledChunkBytes) {
        free_surface_.push_back(std::move(task->surface));
      }
      if (task->volume && task->volume->ReservedBytes() <= kRecycledChunkBytes) {
        free_volume_.push_back(std::move(task->volume));
      }
      task->surface.reset();
      task->volume.reset();
    }
  }

  // Chunk buffers, recycled from earlier slabs when possible (their memory is warm).
  void TakeChunks(SlabTask* task) {
    std::lock_guard<std::mutex> lock(mu_);
    auto take = [](auto& free, auto& into) {
      using Chunk = typename std::remove_reference_t<decltype(into)>::element_type;
      if (free.empty()) {
        into = std::make_unique<Chunk>();
      } else {
        into = std::move(free.back());
        free.pop_back();
      }
    };
    if (options_.extract.surface) take(free_surface_, task->surface);
    if (options_.extract.volume) take(free_volume_, task->volume);
  }

  VolumeGeometry geometry_;
  LabelType type_;
  int threads_;
  size_t max_in_flight_;
  MeshSink* sink_;
  const ExecutionContext* context_;
  SweepOptions options_;
  GridTransform transform_;
  int64_t first_slice_, end_slice_;  // of the piece swept
  SlabStitcher surface_stitcher_, volume_stitcher_;
  int64_t triangles_ = 0;
  SlabCounts volume_pieces_;
  absl::Status status_;
  int64_t slices_ = 0;
  SliceRef previous_;

  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::unique_ptr<SlabTask>> tasks_;
  std::vector<std::unique_ptr<SlabExtractor>> free_extractors_;
  std::vector<std::unique_ptr<SurfaceChunk>> free_surface_;
  std::vector<std::unique_ptr<VolumeChunk>> free_volume_;
  std::unique_ptr<ThreadPool> pool_;  // last: destroyed first
};

absl::Status ValidatePiece(const SlicePiece& piece, int64_t slices) {
  if (piece.first_slice < 0 || piece.end_slice > slices || piece.end_slice - piece.first_slice < 2) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "piece: slices [%d, %d) must lie in the volume's [0, %d) and number 2 or more",
        piece.first_slice, piece.end_slice, slices));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<SlabSweep>> SlabSweep::Create(const VolumeGeometry& geometry,
                                                             LabelType type,
                                                             const SweepOptions& options,
                                                             MeshSink* sink,
                                                             const ExecutionContext* context) {
  if (absl::Status s = ValidateGeometry(geometry); !s.ok()) return s;
  if (options.threads < 1) return absl::InvalidArgumentError("threads must be at least 1");
  if (options.piece.has_value()) MMT_RETURN_IF_ERROR(ValidatePiece(*options.piece, geometry.dims[2]));
  if (sink == nullptr || context == nullptr) {
    return absl::InvalidArgumentError("sweep needs a sink and a context");
  }
  return std::unique_ptr<SlabSweep>(
      new SlabSweep(std::make_unique<Impl>(geometry, type, options, sink, context)));
}

SlabSweep::SlabSweep(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
SlabSweep::~SlabSweep() = default;
absl::Status SlabSweep::AddSlice(SliceRef slice) { return impl_->AddSlice(std::move(slice)); }
absl::Status SlabSweep::Finish() { return impl_->Finish(); }

}  // namespace mmt
