// Compatibility shim: Debian's liblammps-dev headers include "fmt/format.h"
// but LAMMPS was built with its own fmt (v7, namespace fmt::v7_lmp). The
// headers compile against libfmt-dev (v9) once make_args_checked, removed in
// fmt 9, is declared. Its variadic callers (error->all with format
// arguments, utils::logmesg with arguments) must not be used: they would not
// link. The project calls the plain-string overloads only.
#ifndef FRAGMENT_COMPAT_FMT_FORMAT_H
#define FRAGMENT_COMPAT_FMT_FORMAT_H
#include_next <fmt/format.h>

#if FMT_VERSION >= 90000
namespace fmt {
template <typename... Args, typename S>
inline auto make_args_checked(const S &, const Args &...args)
    -> decltype(fmt::make_format_args(args...))
{
  return fmt::make_format_args(args...);
}
}    // namespace fmt
#endif
#endif
