// A process's heap on transparent huge pages, for the command line and the server. A run
// allocates its meshes' arrays once and touches them once or a few times: on 4 KiB pages that
// is a page fault per page, which on this kind of machine (a virtualized guest) costs a sixth
// to a third of the smoothing's and the simplification's time (128 mouse, --smooth 10
// --simplify 0.1: 274 k faults; on 2 MiB pages 44 k, the run 15 % shorter, the same peak
// memory; the server's peak per job the same too). glibc asks for huge pages only when its
// `glibc.malloc.hugetlb` tunable says so, and reads tunables once, at start.
#ifndef MMT_CORE_HUGE_PAGE_HEAP_H_
#define MMT_CORE_HUGE_PAGE_HEAP_H_

namespace mmt {

// Unless GLIBC_TUNABLES is set (the user's own choice, or this already ran), under a
// sanitizer or valgrind (their allocators replace glibc's; valgrind would stop following the
// program), or off glibc: sets GLIBC_TUNABLES=glibc.malloc.hugetlb=1 and executes the program
// again with the same arguments (/proc/self/exe). Returns only when that did not happen, the
// environment as it was. Call first in main, before any thread starts. What is computed does
// not depend on where memory comes from.
void RestartOnHugePageHeap(char** argv);

}  // namespace mmt

#endif  // MMT_CORE_HUGE_PAGE_HEAP_H_
