/* run_file.h -- read a run exported by `python -m rabbit.simulate --export-c FILE`.
 *
 * The file: '#' comment lines; `steps N` (the steps to walk); then one line per field of
 * rabbit_walk_config, `name v1 v2 ...`, with the values written exactly (17 significant
 * digits, inf, nan). Field names and lengths come from the C core itself
 * (rabbit_walk_fields), so this reader knows no layout of its own.
 */
#ifndef RUN_FILE_H
#define RUN_FILE_H

#include <stdio.h>

#include "rabbit_walk.h"

/* Fills cfg (starting from rabbit_walk_default_config) and *steps; comment lines are kept
 * in comments (up to size bytes, NUL-terminated). Returns 0, or -1 with a message in err. */
int run_file_read(const char* path, rabbit_walk_config* cfg, long* steps, char* comments,
                  size_t size, char* err, size_t err_size);

#endif /* RUN_FILE_H */
