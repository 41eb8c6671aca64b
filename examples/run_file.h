/* run_file.h -- read a run exported by `python -m rabbit.simulate --export-c FILE`.
 *
 * The file: '#' comment lines; `steps N` (the steps to walk); then one line per field of
 * rabbit_walk_config and of the scenario driver's rabbit_walk_scenario, `name v1 v2 ...`,
 * with the values written exactly (integers; doubles with 17 significant digits, inf, nan).
 * Field names, offsets, lengths and types come from the C core itself (rabbit_walk_fields),
 * so this reader knows no layout of its own. The last line, `end LINES CRC32`, seals the file:
 * the number of lines before it and the CRC-32 (zlib's, 8 hex digits) of every byte before
 * it. A file without it (cut short, or written before run files were sealed), or whose count
 * or checksum differs (lines deleted, duplicated, edited), is refused: re-export it. A program
 * that edits a run file reseals it with rabbit.walk_config.seal.
 */
#ifndef RUN_FILE_H
#define RUN_FILE_H

#include <stdio.h>

#include "rabbit_walk.h"
#include "rabbit_walk_scenario.h"

#define RUN_FILE_MAX_STEPS 1e9 /* the largest `steps` (a step's index is an int) */

/* Fills cfg and sc (starting from rabbit_walk_default_config, rabbit_walk_scenario_default)
 * and *steps; comment lines are kept in comments (up to size bytes, NUL-terminated).
 * Returns 0, or -1 with a one-line message in err (what is wrong and what to do). */
int run_file_read(const char* path, rabbit_walk_config* cfg, rabbit_walk_scenario* sc,
                  long* steps, char* comments, size_t size, char* err, size_t err_size);

#endif /* RUN_FILE_H */
