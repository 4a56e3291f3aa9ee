// `mmt phantom`: synthetic label volumes.
#ifndef MMT_CLIENT_PHANTOM_COMMAND_H_
#define MMT_CLIENT_PHANTOM_COMMAND_H_

#include <cstdint>
#include <string>

namespace mmt {

struct PhantomCommandOptions {
  std::string kind;    // mouse, spheres, random
  std::string output;  // .nii.gz, .nii, .nrrd, .mha, ...
  int64_t size = 0;    // 0: the kind's default (mouse 128, spheres 64, random 32)
  int labels = 0;      // 0: the kind's default (spheres 4, random 4)
  uint64_t seed = 1;
  bool quiet = false;
};

int RunPhantomCommand(const PhantomCommandOptions& options);

}  // namespace mmt

#endif  // MMT_CLIENT_PHANTOM_COMMAND_H_
