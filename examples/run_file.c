/* run_file.c -- see run_file.h. Plain C99. */
#include "run_file.h"

#include <ctype.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

static int parse_value(const char* s, double* v) {
  char* end;
  if (strcmp(s, "inf") == 0) {
    *v = INFINITY;
    return 1;
  }
  if (strcmp(s, "-inf") == 0) {
    *v = -INFINITY;
    return 1;
  }
  if (strcmp(s, "nan") == 0) {
    *v = NAN;
    return 1;
  }
  *v = strtod(s, &end);
  return end != s && *end == '\0';
}

/* The field `name` of the config or the scenario table: its struct's base in *base, offset
 * [bytes], length and type; 0 if unknown. */
static int find_field(const char* name, rabbit_walk_config* cfg, rabbit_walk_scenario* sc,
                      char** base, long* offset, long* length, int* type) {
  static const int tables[2] = {RABBIT_WALK_TABLE_CONFIG, RABBIT_WALK_TABLE_SCENARIO};
  const char* n;
  int t, i, count;
  for (t = 0; t < 2; ++t) {
    count = rabbit_walk_fields(tables[t], -1, &n, offset, length, type);
    for (i = 0; i < count; ++i) {
      rabbit_walk_fields(tables[t], i, &n, offset, length, type);
      if (strcmp(n, name) != 0) continue;
      *base = t == 0 ? (char*)cfg : (char*)sc;
      return 1;
    }
  }
  return 0;
}

/* Store v as element k of a field of type `type` at p; 0 if v does not fit the type. */
static int store(char* p, int type, long k, double v) {
  if (type == RABBIT_WALK_INT) {
    const int i = (int)v;
    if ((double)i != v) return 0;
    memcpy(p + k * (long)sizeof(int), &i, sizeof i);
    return 1;
  }
  memcpy(p + k * (long)sizeof(double), &v, sizeof v);
  return 1;
}

static char* read_all(const char* path) {
  FILE* in = fopen(path, "rb");
  char* buf;
  long n;
  if (!in) return NULL;
  if (fseek(in, 0, SEEK_END) != 0 || (n = ftell(in)) < 0 || fseek(in, 0, SEEK_SET) != 0) {
    fclose(in);
    return NULL;
  }
  buf = malloc((size_t)n + 1);
  if (buf && fread(buf, 1, (size_t)n, in) != (size_t)n) {
    free(buf);
    buf = NULL;
  }
  if (buf) buf[n] = '\0';
  fclose(in);
  return buf;
}

int run_file_read(const char* path, rabbit_walk_config* cfg, rabbit_walk_scenario* sc,
                  long* steps, char* comments, size_t size, char* err, size_t err_size) {
  char *text = read_all(path), *line, *next, *tok, *save, *base = NULL;
  size_t used = 0;
  int lineno = 0;
  if (!text) {
    snprintf(err, err_size, "%s: cannot read the file", path);
    return -1;
  }
  rabbit_walk_default_config(cfg);
  rabbit_walk_scenario_default(sc);
  *steps = -1;
  if (size) comments[0] = '\0';
  for (line = text; line && *line; line = next) {
    char name[64];
    long offset = 0, length = 0, k = 0;
    int type = RABBIT_WALK_DOUBLE;
    next = strchr(line, '\n');
    if (next) *next++ = '\0';
    ++lineno;
    while (isspace((unsigned char)*line)) ++line;
    if (*line == '\0') continue;
    if (*line == '#') {
      size_t n = strlen(line);
      if (used + n + 2 < size) {
        memcpy(comments + used, line, n);
        used += n;
        comments[used++] = '\n';
        comments[used] = '\0';
      }
      continue;
    }
    save = line;
    while (*save && !isspace((unsigned char)*save)) ++save;
    if ((size_t)(save - line) >= sizeof name) {
      snprintf(err, err_size, "%s:%d: field name too long", path, lineno);
      free(text);
      return -1;
    }
    memcpy(name, line, (size_t)(save - line));
    name[save - line] = '\0';
    if (strcmp(name, "steps") == 0) {
      offset = -1;
      length = 1;
    } else if (!find_field(name, cfg, sc, &base, &offset, &length, &type)) {
      snprintf(err, err_size, "%s:%d: unknown field '%s' (from another version?)", path, lineno,
               name);
      free(text);
      return -1;
    }
    for (tok = save; *tok;) {
      char* start;
      double v;
      while (isspace((unsigned char)*tok)) ++tok;
      if (!*tok) break;
      start = tok;
      while (*tok && !isspace((unsigned char)*tok)) ++tok;
      if (*tok) *tok++ = '\0';
      if (k >= length || !parse_value(start, &v) ||
          (offset >= 0 && !store(base + offset, type, k, v))) {
        snprintf(err, err_size, "%s:%d: field '%s': bad or too many values", path, lineno, name);
        free(text);
        return -1;
      }
      if (offset < 0) *steps = (long)v;
      ++k;
    }
  }
  free(text);
  if (*steps < 0) {
    snprintf(err, err_size, "%s: no 'steps N' line", path);
    return -1;
  }
  return 0;
}
