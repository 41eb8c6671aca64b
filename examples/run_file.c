/* run_file.c -- see run_file.h. Plain C99. */
#include "run_file.h"

#include <ctype.h>
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>

#define RUN_FILE_MAX_BYTES (64L << 20) /* far beyond any exported run (about 20 kB) */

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
    int i;
    if (!(v >= INT_MIN && v <= INT_MAX) || v != floor(v)) return 0; /* NaN too: no UB cast */
    i = (int)v;
    memcpy(p + k * (long)sizeof(int), &i, sizeof i);
    return 1;
  }
  memcpy(p + k * (long)sizeof(double), &v, sizeof v);
  return 1;
}

/* The whole file in a NUL-terminated buffer (*n bytes before the NUL), read in chunks: no
 * ftell, which gives nonsense for a directory or a pipe. NULL with a message in err. */
static char* read_all(const char* path, size_t* n, char* err, size_t err_size) {
  FILE* in;
  char *buf = NULL, *grown;
  size_t cap = 0, got;
  errno = 0;
  in = fopen(path, "rb");
  if (!in) {
    snprintf(err, err_size, "%s: cannot open it (%s)", path, errno ? strerror(errno) : "?");
    return NULL;
  }
  *n = 0;
  for (;;) {
    if (*n + 1 >= cap) {
      cap = cap ? 2 * cap : 65536;
      if (cap > RUN_FILE_MAX_BYTES || !(grown = realloc(buf, cap))) {
        snprintf(err, err_size, "%s: larger than %ld MB: not a run file", path,
                 RUN_FILE_MAX_BYTES >> 20);
        break;
      }
      buf = grown;
    }
    errno = 0;
    got = fread(buf + *n, 1, cap - 1 - *n, in);
    *n += got;
    if (got > 0) continue;
    if (ferror(in)) {
      snprintf(err, err_size, "%s: cannot read it (%s)", path,
               errno ? strerror(errno) : "read error");
      break;
    }
    buf[*n] = '\0';
    fclose(in);
    return buf;
  }
  free(buf);
  fclose(in);
  return NULL;
}

/* CRC-32 (IEEE 802.3, as zlib.crc32) of n bytes. */
static unsigned long crc32_of(const char* p, size_t n) {
  unsigned long crc = 0xFFFFFFFFUL;
  size_t i;
  int b;
  for (i = 0; i < n; ++i) {
    crc ^= (unsigned char)p[i];
    for (b = 0; b < 8; ++b) crc = (crc >> 1) ^ (0xEDB88320UL & (0UL - (crc & 1UL)));
  }
  return crc ^ 0xFFFFFFFFUL;
}

#define REEXPORT "re-export it (python -m rabbit.simulate ... --export-c FILE)"

/* The last line must be `end LINES CRC32`: the number of lines before it and the CRC-32 (8
 * hex digits) of every byte before it. Cuts the text at the end line; 0, or -1 with err. */
static int check_end(const char* path, char* text, size_t n, char* err, size_t err_size) {
  char *last, *end;
  long lines = 0, want;
  unsigned long crc, want_crc;
  size_t body, i;
  if (n == 0 || text[n - 1] != '\n') last = NULL;
  else {
    for (body = n - 1; body > 0 && text[body - 1] != '\n'; --body) {
    }
    last = text + body;
  }
  if (!last || strncmp(last, "end ", 4) != 0) {
    snprintf(err, err_size,
             "%s: no 'end' line at the end: the file is cut short, has text appended, or is "
             "from a rabbit before run files were sealed; " REEXPORT, path);
    return -1;
  }
  errno = 0;
  want = strtol(last + 4, &end, 10);
  for (i = 1; i <= 8 && *end == ' '; ++i) /* exactly 8 hex digits after one space */
    if (!isxdigit((unsigned char)end[i])) break;
  want_crc = i == 9 ? strtoul(end + 1, &end, 16) : 0;
  if (errno || want < 0 || i != 9 || *end != '\n') {
    snprintf(err, err_size, "%s: a bad 'end' line (want 'end LINES CRC32'); " REEXPORT, path);
    return -1;
  }
  body = (size_t)(last - text);
  for (i = 0; i < body; ++i) lines += text[i] == '\n';
  crc = crc32_of(text, body);
  if (lines != want) {
    snprintf(err, err_size, "%s: %ld lines before its 'end' line, %ld when written: lines "
             "were cut, deleted or added; " REEXPORT, path, lines, want);
    return -1;
  }
  if (crc != want_crc) {
    snprintf(err, err_size, "%s: checksum %08lx, %08lx when written: the file was edited or "
             "damaged; " REEXPORT ", or reseal a deliberate edit (rabbit.walk_config.seal)",
             path, crc, want_crc);
    return -1;
  }
  *last = '\0';
  return 0;
}

/* The value of `steps`: a whole number from 1 to RUN_FILE_MAX_STEPS. */
static int steps_value(double v, long* steps) {
  if (!(v >= 1 && v <= RUN_FILE_MAX_STEPS) || v != floor(v)) return 0;
  *steps = (long)v;
  return 1;
}

/* Frees text, writes the message (printf format) into err and returns -1. */
static int fail(char* text, char* err, size_t err_size, const char* format, ...) {
  va_list ap;
  va_start(ap, format);
  vsnprintf(err, err_size, format, ap);
  va_end(ap);
  free(text);
  return -1;
}

static void keep_comment(const char* line, char* comments, size_t size, size_t* used) {
  size_t n = strlen(line);
  if (*used + n + 2 < size) {
    memcpy(comments + *used, line, n);
    *used += n;
    comments[(*used)++] = '\n';
    comments[*used] = '\0';
  }
}

int run_file_read(const char* path, rabbit_walk_config* cfg, rabbit_walk_scenario* sc,
                  long* steps, char* comments, size_t size, char* err, size_t err_size) {
  char *text, *line, *next, *tok, *save, *base = NULL;
  size_t used = 0, n = 0;
  int lineno = 0;
  if (!(text = read_all(path, &n, err, err_size))) return -1;
  if (check_end(path, text, n, err, err_size) != 0) {
    free(text);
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
      keep_comment(line, comments, size, &used);
      continue;
    }
    save = line;
    while (*save && !isspace((unsigned char)*save)) ++save;
    if ((size_t)(save - line) >= sizeof name)
      return fail(text, err, err_size, "%s:%d: field name too long", path, lineno);
    memcpy(name, line, (size_t)(save - line));
    name[save - line] = '\0';
    if (strcmp(name, "steps") == 0) {
      offset = -1;
      length = 1;
    } else if (!find_field(name, cfg, sc, &base, &offset, &length, &type)) {
      return fail(text, err, err_size, "%s:%d: unknown field '%s' (from another version?)", path,
                  lineno, name);
    }
    for (tok = save; *tok;) {
      char* start;
      double v;
      while (isspace((unsigned char)*tok)) ++tok;
      if (!*tok) break;
      start = tok;
      while (*tok && !isspace((unsigned char)*tok)) ++tok;
      if (*tok) *tok++ = '\0';
      if (k >= length)
        return fail(text, err, err_size, "%s:%d: field '%s': too many values (%ld at most)",
                    path, lineno, name, length);
      if (!parse_value(start, &v))
        return fail(text, err, err_size, "%s:%d: field '%s': '%s' is not a number", path,
                    lineno, name, start);
      if (offset >= 0 && !store(base + offset, type, k, v))
        return fail(text, err, err_size, "%s:%d: field '%s': '%s' is not an int", path,
                    lineno, name, start);
      if (offset < 0 && !steps_value(v, steps))
        return fail(text, err, err_size, "%s:%d: steps must be a whole number from 1 to %.0f, "
                    "not '%s'", path, lineno, RUN_FILE_MAX_STEPS, start);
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
