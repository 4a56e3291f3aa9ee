// mmt: multiregional marching tetrahedra meshing of segmented label volumes.
#include <grpc/support/log.h>

#include <cstdlib>
#include <string>

#include "CLI/CLI.hpp"
#include "client/health_command.h"
#include "core/huge_page_heap.h"
#include "client/mesh_command.h"
#include "client/phantom_command.h"
#include "client/render_command.h"
#include "spdlog/sinks/stdout_color_sinks.h"
#include "spdlog/spdlog.h"

int main(int argc, char** argv) {
  mmt::RestartOnHugePageHeap(argv);
  auto logger = spdlog::stderr_color_st("mmt");
  logger->set_pattern("mmt: %^%l%$: %v");
  spdlog::set_default_logger(logger);

  CLI::App app{"mmt: closed multi-region surfaces and conforming volume meshes from label volumes"};
  app.require_subcommand(1);

  mmt::MeshCommandOptions mesh;
  CLI::App* mesh_cmd = app.add_subcommand("mesh", "Mesh a label volume (NIfTI, NRRD, MetaImage)");
  mesh_cmd->add_option("INPUT", mesh.input, "Label volume: .nii, .nii.gz, .nrrd, .nhdr, .mha, .mhd")
      ->required();
  mesh_cmd->add_option("--surface", mesh.surface,
                       "Interface mesh, every interface once: .vtu, .vtk, .ply or .msh");
  mesh_cmd->add_option("--region-surfaces", mesh.region_surfaces,
                       "Directory for one closed surface per region (region_<label>.<ext>)");
  mesh_cmd->add_option("--region-format", mesh.region_format, "stl, obj, ply or off")
      ->capture_default_str();
  mesh_cmd->add_option("--volume", mesh.volume,
                       "Region-tagged volume mesh: .vtu, .msh, .mesh (Medit), .node/.ele "
                       "(TetGen) or mmc:PREFIX (MMC node_/elem_PREFIX.dat)");
  mesh_cmd->add_flag("--pure-tets", mesh.pure_tets,
                     "Volume in tetrahedra only (prisms and pyramids split conformingly)");
  mesh_cmd->add_option("--report", mesh.report, "JSON report of input, meshes and timings");
  mesh_cmd->add_option("--threads", mesh.threads, "Worker threads (0: all cores)")
      ->capture_default_str();
  mesh_cmd->add_option("--exclude", mesh.exclude,
                       "Labels left out of the volume mesh (comma-separated) or 'none'")
      ->capture_default_str();
  mesh_cmd->add_option("--downsample", mesh.downsample,
                       "Mode filter over KxKxK blocks before meshing")
      ->capture_default_str();
  mesh_cmd->add_option("--crop", mesh.crop,
                       "Mesh only the voxel index box x0:x1,y0:y1,z0:z1 (half-open; empty bounds "
                       "mean the volume's ends)");
  mesh_cmd->add_flag("--binary", mesh.binary, "Binary Gmsh .msh output (surface and volume)");
  mesh_cmd->add_option("--smooth", mesh.smooth, "Smoothing iterations (surface, and volume if asked)")
      ->capture_default_str();
  mesh_cmd->add_option("--smooth-method", mesh.smooth_method,
                       "sinc (windowed-sinc low pass, volumes kept), taubin (no shrinkage) or laplacian")
      ->capture_default_str();
  mesh_cmd->add_option("--pass-band", mesh.pass_band, "Sinc: pass band in (0, 2); lower is smoother (0: chosen from --smooth, "
                       "see README)")
      ->capture_default_str();
  mesh_cmd->add_option("--max-move", mesh.max_move,
                       "Keep every vertex within D mm of where it was extracted (0: one voxel; "
                       "negative: no limit)")
      ->capture_default_str();
  mesh_cmd->add_option("--lambda", mesh.lambda, "Smoothing step factor")->capture_default_str();
  mesh_cmd->add_option("--mu", mesh.mu, "Taubin's second step factor (negative)")->capture_default_str();
  mesh_cmd->add_option("--simplify", mesh.simplify,
                       "Keep these fractions of the surface's triangles, e.g. 0.1 or 0.5,0.2,0.05, "
                       "and/or these triangle counts, e.g. 50000t (one surface per level, the "
                       "fraction or count in its name)");
  mesh_cmd->add_option("--target-triangles", mesh.target_triangles,
                       "Simplify to this many triangles (one more level, like --simplify Nt)");
  mesh_cmd->add_option("--max-error", mesh.max_error,
                       "Stop simplifying before the surface moves further than this (mm)");
  mesh_cmd->add_option("--max-distance", mesh.max_distance,
                       "Keep every vertex of the extracted surface within this distance of the "
                       "simplified one (mm; default half the smallest voxel spacing)");
  mesh_cmd->add_option("--min-angle", mesh.min_angle,
                       "Refuse collapses that make triangles with a smaller angle (degrees)")
      ->capture_default_str();
  mesh_cmd->add_option("--smooth-after", mesh.smooth_after,
                       "Smoothing iterations on each simplified surface")
      ->capture_default_str();
  mesh_cmd->add_option("--fe-volume", mesh.fe_volume,
                       "Finite-element tetrahedral mesh of each surface level (TetGen; the "
                       "surface kept exactly): .vtu, .msh, .mesh, .node/.ele or mmc:PREFIX");
  mesh_cmd->add_option("--fe-max-edge", mesh.fe_max_edge,
                       "With --fe-volume: largest interior edge wanted, mm (0: graded freely)")
      ->capture_default_str();
  mesh_cmd->add_option("--fe-quality", mesh.fe_quality,
                       "With --fe-volume: largest radius-edge ratio of interior tetrahedra (>= 1)")
      ->capture_default_str();
  mesh_cmd->add_flag("-q,--quiet", mesh.quiet, "No summary on stdout");
  mesh_cmd->add_option("--server", mesh.server,
                       "Mesh on an mmt-server at HOST:PORT (same options, same files); several, "
                       "comma-separated: split the volume among them (scale-out)");
  mesh_cmd->add_flag("--scale-out", mesh.scale_out,
                     "With --server HOST:PORT: split the volume among all of HOST's addresses");
  mesh_cmd->add_option("--deadline", mesh.deadline,
                       "With --server: give up after this many seconds (0: never)")
      ->capture_default_str();
  mesh_cmd->add_option("--retries", mesh.retries,
                       "With --server: retries when it is unavailable or full")
      ->capture_default_str();
  mesh_cmd->add_option("--codec", mesh.codec, "With --server: upload compression, none|deflate|zstd")
      ->capture_default_str();
  mesh_cmd->add_flag("--tls", mesh.tls, "With --server: TLS (the system's CAs, or --tls-ca)");
  mesh_cmd->add_option("--tls-ca", mesh.tls_ca, "With --tls: the CA that signed the server (PEM)");
  mesh_cmd->add_option("--tls-cert", mesh.tls_cert, "With --tls: a client certificate (PEM)");
  mesh_cmd->add_option("--tls-key", mesh.tls_key, "With --tls: the client certificate's key (PEM)");
  mesh_cmd->add_option("--token-file", mesh.token_file,
                       "With --server: a file holding the bearer token (default: $MMT_TOKEN)");
  mesh_cmd->add_option("--chunk-kib", mesh.chunk_kib,
                       "With --server: largest response message, KiB")
      ->capture_default_str();
  mesh_cmd->add_option("--mesh-encoding", mesh.mesh_encoding,
                       "With --server: how meshes come back, compact|plain (same files)")
      ->capture_default_str();

  bool verbose = false;
  mesh_cmd->add_flag("--verbose", verbose, "With --server: gRPC's own log lines on stderr too");

  mesh_cmd->add_option("--preview", mesh.preview,
                       "A PNG of the meshes made: 3-D view, slices with the mesh, legend");
  mesh_cmd->add_option("--preview-cut", mesh.preview_cut,
                       "With --preview: cut the 3-D view along x, y or z (inner regions show)");
  mesh_cmd->add_option("--preview-size", mesh.preview_size, "With --preview: WIDTHxHEIGHT pixels")
      ->capture_default_str();

  mmt::RenderCommandOptions render;
  CLI::App* render_cmd =
      app.add_subcommand("render", "Draw a surface or volume mesh mmt wrote (.vtu, .vtk) to PNG, SVG or PDF");
  render_cmd->add_option("MESH", render.mesh, "Interface or volume mesh (.vtu; .vtk surface)")->required();
  render_cmd->add_option("OUTPUT", render.output, "Picture: .png, .svg or .pdf")->required();
  render_cmd->add_option("--view", render.view, "3d, slices or both")->capture_default_str();
  render_cmd->add_option("--labels", render.labels,
                         "Regions drawn in the 3-D view, comma-separated (default: all but 0)");
  render_cmd->add_option("--cut", render.cut,
                         "Cut away the half nearer the viewer along x, y or z");
  render_cmd->add_option("--volume-image", render.volume_image,
                         "The label volume the mesh was made from (for the slices)");
  render_cmd->add_option("--size", render.size, "WIDTHxHEIGHT pixels")->capture_default_str();
  render_cmd->add_flag("-q,--quiet", render.quiet, "No summary on stdout");

  mmt::PhantomCommandOptions phantom;
  CLI::App* phantom_cmd = app.add_subcommand("phantom", "Write a synthetic label volume");
  phantom_cmd->add_option("KIND", phantom.kind, "mouse, spheres or random")
      ->required()
      ->check(CLI::IsMember({"mouse", "spheres", "random"}));
  phantom_cmd->add_option("OUTPUT", phantom.output, "Output image, e.g. mouse.nii.gz")->required();
  phantom_cmd->add_option("--size", phantom.size,
                          "Voxels along x (mouse: size x 3/4 size x size; default 128; spheres "
                          "64; random 32)");
  phantom_cmd->add_option("--labels", phantom.labels, "Labels (spheres, random; default 4)");
  phantom_cmd->add_option("--seed", phantom.seed, "Random seed")->capture_default_str();
  phantom_cmd->add_flag("-q,--quiet", phantom.quiet, "No summary on stdout");

  mmt::HealthCommandOptions health;
  CLI::App* health_cmd = app.add_subcommand("health", "A server's health (exit 0 when SERVING)");
  health_cmd->add_option("--server", health.server, "HOST:PORT")->required();
  health_cmd->add_option("--service", health.service,
                         "'' (overall; NOT_SERVING while draining), mmt.v1.MeshService, or liveness")
      ->capture_default_str();
  health_cmd->add_option("--timeout", health.timeout_s, "Seconds")->capture_default_str();
  health_cmd->add_flag("--tls", health.tls, "TLS (the system's CAs, or --tls-ca)");
  health_cmd->add_option("--tls-ca", health.tls_ca, "With --tls: the CA that signed the server (PEM)");
  health_cmd->add_flag("--verbose", verbose, "gRPC's own log lines on stderr too");

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::string what = e.what();
    spdlog::error("{} (see mmt --help)", what);
    return 2;
  }
  // gRPC logs its own view of a failure ("E1215 ... Handshake failed ...") on stderr; the
  // user gets mmt's one line instead, which says the same and what to do. GRPC_VERBOSITY, when
  // set, is the user's choice.
  if (!verbose && std::getenv("GRPC_VERBOSITY") == nullptr) {
    gpr_set_log_function([](gpr_log_func_args*) {});
  }
  if (mesh_cmd->parsed()) return mmt::RunMeshCommand(mesh);
  if (render_cmd->parsed()) return mmt::RunRenderCommand(render);
  if (phantom_cmd->parsed()) return mmt::RunPhantomCommand(phantom);
  if (health_cmd->parsed()) return mmt::RunHealthCommand(health);
  return 2;
}
