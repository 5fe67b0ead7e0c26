#pragma once

namespace clap::eval {
// The paper's Tables I and II as CSV (header line first).
const char* paper_tables_csv();
}  // namespace clap::eval
