// Whether bytes are well-formed UTF-8: what proto3 requires of every `string` field, checked
// where names enter (recipes, model files) so the error can say which one.
#ifndef TDBN_CORE_UTIL_UTF8_H_
#define TDBN_CORE_UTIL_UTF8_H_

#include <string_view>

namespace tdbn::util {

// RFC 3629: no overlong forms, no surrogates (U+D800..U+DFFF), nothing above U+10FFFF.
bool IsValidUtf8(std::string_view bytes);

}  // namespace tdbn::util

#endif  // TDBN_CORE_UTIL_UTF8_H_
