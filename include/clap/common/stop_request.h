// A stop asked for from outside while long work runs (Ctrl-C, `kill`, a
// batch system's SIGTERM). Work that can end early and whole — a collection
// between episodes — checks stop_requested() between its units, finishes the
// unit in hand, and reports what it did; nothing half-written is left.
#pragma once

namespace clap {

// From now on SIGINT and SIGTERM ask for a stop instead of killing. A second
// one of either kills as usual, for work that does not check in time.
void stop_on_signals();

bool stop_requested();

// What the signal handler does; for tests and for callers that stop on
// their own grounds.
void request_stop();
void clear_stop_request();

}  // namespace clap
