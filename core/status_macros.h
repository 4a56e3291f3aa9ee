// Status propagation helpers (Abseil 20220623 ships none).
#ifndef MMT_CORE_STATUS_MACROS_H_
#define MMT_CORE_STATUS_MACROS_H_

#include "absl/status/status.h"
#include "absl/status/statusor.h"

#define MMT_STATUS_CONCAT_INNER_(a, b) a##b
#define MMT_STATUS_CONCAT_(a, b) MMT_STATUS_CONCAT_INNER_(a, b)

// Returns from the enclosing function if `expr` is not OK.
#define MMT_RETURN_IF_ERROR(expr)                  \
  do {                                             \
    const ::absl::Status mmt_status_ = (expr);     \
    if (!mmt_status_.ok()) return mmt_status_;     \
  } while (false)

// `lhs = value of expr`, or returns its status from the enclosing function.
#define MMT_ASSIGN_OR_RETURN(lhs, expr) \
  MMT_ASSIGN_OR_RETURN_IMPL_(MMT_STATUS_CONCAT_(mmt_statusor_, __LINE__), lhs, expr)
#define MMT_ASSIGN_OR_RETURN_IMPL_(statusor, lhs, expr) \
  auto statusor = (expr);                               \
  if (!statusor.ok()) return statusor.status();         \
  lhs = std::move(statusor).value()

#endif  // MMT_CORE_STATUS_MACROS_H_
