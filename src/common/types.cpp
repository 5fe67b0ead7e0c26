#include "clap/common/types.h"

namespace clap {

std::string_view to_string(ContactRegime regime) {
  switch (regime) {
    case ContactRegime::kSealed: return "sealed";
    case ContactRegime::kLeaking: return "leaking";
    case ContactRegime::kOpen: return "open";
    case ContactRegime::kUnknown: return "unknown";
  }
  return "unknown";
}

std::string_view to_string(SuctionCode code) {
  return code == SuctionCode::kSuck ? "suck" : "release";
}

}  // namespace clap
