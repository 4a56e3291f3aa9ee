// Orders a simplification pass's candidates by cost: a stable LSD radix sort of small keys.
#ifndef MMT_CORE_REFINE_COST_ORDER_H_
#define MMT_CORE_REFINE_COST_ORDER_H_

#include <cstdint>
#include <vector>

namespace mmt {

// One candidate's place in the order: `cost` is not negative and not NaN (+0, never -0: then its
// bits order as its value), `scatter` breaks ties of cost, `index` rides along.
struct CostKey {
  double cost;
  uint32_t scatter;
  int32_t index;
};

// Sorts `keys` by (cost, scatter), stable: keys equal in both keep their relative order. The
// same order as std::stable_sort by that pair. `scratch`: reused storage, any contents.
void SortByCost(std::vector<CostKey>* keys, std::vector<CostKey>* scratch);

}  // namespace mmt

#endif  // MMT_CORE_REFINE_COST_ORDER_H_
