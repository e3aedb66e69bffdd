/* Callgrind client requests for benchmarks/instructions.py: count the instructions of chosen regions only.
 * Outside valgrind every request is a no-op (a few instructions). */
#include <valgrind/callgrind.h>

void region_start(void) { CALLGRIND_ZERO_STATS; CALLGRIND_START_INSTRUMENTATION; CALLGRIND_TOGGLE_COLLECT; }
void region_stop(const char* name) { CALLGRIND_TOGGLE_COLLECT; CALLGRIND_DUMP_STATS_AT(name); }
