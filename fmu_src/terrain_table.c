/* POSIX 2008 for open/fstat, nanosecond mtimes and uselocale under -std=c11. */
#define _POSIX_C_SOURCE 200809L
#ifdef __APPLE__
#define _DARWIN_C_SOURCE
#endif
#include <errno.h>
#include <locale.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#ifndef _WIN32
#include <fcntl.h>
#include <unistd.h>
#endif

#include "terrain_table.h"

enum { MAX_LINE = 510 };  /* characters per line, without the line end */
static const char BOM[3] = {'\xEF', '\xBB', '\xBF'};

/* ---- Numbers in the C locale ---------------------------------------------------------- */

/* strtod follows the host's LC_NUMERIC: under a German locale "0.5" would stop at '.'.
 * The parse therefore runs with the "C" numeric conventions on this thread. */
#ifdef _WIN32
typedef struct { _locale_t c; } NumberLocale;
static int number_locale_begin(NumberLocale *l) { return (l->c = _create_locale(LC_NUMERIC, "C")) != NULL; }
static void number_locale_end(NumberLocale *l) { _free_locale(l->c); }
static double parse_double(const NumberLocale *l, const char *text, char **end)
{
    return _strtod_l(text, end, l->c);
}
#else
typedef struct { locale_t c, previous; } NumberLocale;
static int number_locale_begin(NumberLocale *l)
{
    l->c = newlocale(LC_ALL_MASK, "C", (locale_t)0);
    if (l->c == (locale_t)0) return 0;
    l->previous = uselocale(l->c);
    return 1;
}
static void number_locale_end(NumberLocale *l)
{
    uselocale(l->previous);
    freelocale(l->c);
}
static double parse_double(const NumberLocale *l, const char *text, char **end)
{
    (void)l;  /* strtod uses the thread's locale, set by number_locale_begin */
    return strtod(text, end);
}
#endif

/* ---- Parsing ----------------------------------------------------------------------------- */

typedef struct {
    const char *name;
    AllocateZeroed allocate;
    Release release;
    NumberLocale locale;
    size_t line_number, capacity;
    char *message;
    size_t message_size;
} Parser;

/* Write "terrain table 'NAME' line N: ..." into the message; returns 1 (failed). */
static int fail(Parser *p, const char *format, ...)
{
    const int used = snprintf(p->message, p->message_size, "terrain table '%s' line %zu: ",
                              p->name, p->line_number);
    if (used >= 0 && (size_t)used < p->message_size) {
        va_list args;
        va_start(args, format);
        vsnprintf(p->message + used, p->message_size - (size_t)used, format, args);
        va_end(args);
    }
    return 1;
}

static int is_blank_char(char c)
{
    return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f';
}

static int is_blank(const char *line)
{
    while (is_blank_char(*line)) line++;
    return *line == '\0';
}

/* The number filling the field at text (up to ',' or the end, blanks around allowed):
 * returns where the field ends, or NULL if it is not a number. nan and inf are numbers. */
static const char *number_field(const Parser *p, const char *text, double *value)
{
    char *end;
    *value = parse_double(&p->locale, text, &end);  /* overflow gives +-inf, underflow ~0 */
    if (end == text) return NULL;
    while (is_blank_char(*end)) end++;
    return *end == ',' || *end == '\0' ? end : NULL;
}

typedef enum { ROW_OK, ROW_NOT_NUMBERS, ROW_NOT_FINITE } RowStatus;

static RowStatus parse_row(const Parser *p, const char *line, double *time, double *height)
{
    const char *rest = number_field(p, line, time);
    if (!rest || *rest != ',') return ROW_NOT_NUMBERS;
    rest = number_field(p, rest + 1, height);
    if (!rest || *rest != '\0') return ROW_NOT_NUMBERS;
    return isfinite(*time) && isfinite(*height) ? ROW_OK : ROW_NOT_FINITE;
}

/* A header such as "time,y_ground" has no numeric field; "nan,0" or "0,abc" are
 * broken data rows, not headers, so that no data is dropped silently. */
static int is_header(const Parser *p, const char *line)
{
    for (const char *field = line;;) {
        double ignored;
        if (number_field(p, field, &ignored)) return 0;
        const char *comma = strchr(field, ',');
        if (!comma) return 1;
        field = comma + 1;
    }
}

/* Append a row, doubling the arrays as needed. */
static int append_row(Parser *p, TerrainTable *t, double time, double height)
{
    if (t->n == p->capacity) {
        const size_t grown = p->capacity ? 2 * p->capacity : 1024;
        double *new_time = p->allocate(grown, sizeof(double));
        double *new_height = p->allocate(grown, sizeof(double));
        if (!new_time || !new_height) {
            p->release(new_time);
            p->release(new_height);
            return 0;
        }
        if (t->n) {
            memcpy(new_time, t->time, t->n * sizeof(double));
            memcpy(new_height, t->height, t->n * sizeof(double));
        }
        p->release(t->time);
        p->release(t->height);
        t->time = new_time;
        t->height = new_height;
        p->capacity = grown;
    }
    t->time[t->n] = time;
    t->height[t->n] = height;
    t->n++;
    return 1;
}

/* Check the segment a new row closes, then append it; 1 if the row is refused. */
static int add_row(Parser *p, TerrainTable *t, double time, double height)
{
    if (t->n > 0) {
        const double previous_time = t->time[t->n - 1], previous_height = t->height[t->n - 1];
        if (!(time > previous_time))
            return fail(p, "time %g does not increase (previous %g); sort the rows by time "
                        "and drop repeated times", time, previous_time);
        const double span = time - previous_time, slope = (height - previous_height) / span;
        if (!isfinite(span) || !isfinite(slope))
            return fail(p, "the segment from the previous row has a non-finite time span or "
                        "slope (%g m over %g s); space the rows further apart or scale the heights",
                        height - previous_height, span);
    }
    if (!append_row(p, t, time, height)) return fail(p, "out of memory");
    return 0;
}

static int contains_bom(const char *text, size_t length)
{
    for (size_t i = 0; i + sizeof BOM <= length; i++)
        if (memcmp(text + i, BOM, sizeof BOM) == 0) return 1;
    return 0;
}

/* One line without its '\n'; 1 if it is an error. */
static int parse_line(Parser *p, TerrainTable *table, const char *text, size_t length)
{
    if (length > 0 && text[length - 1] == '\r') length--;  /* CRLF line end */
    /* A NUL first: a binary or UTF-16 file is named as such, not blamed on a long line. */
    const char *nul = memchr(text, '\0', length);
    if (nul)
        return fail(p, "NUL byte at column %zu; the file is binary or UTF-16: save it as "
                    "plain ASCII or UTF-8 text", (size_t)(nul - text) + 1);
    if (length > MAX_LINE) return fail(p, "line longer than %d characters; is this a CSV table?", MAX_LINE);
    if (contains_bom(text, length))
        return fail(p, "a UTF-8 byte-order mark is allowed only at the start of the file; remove it");
    char line[MAX_LINE + 1];
    memcpy(line, text, length);
    line[length] = '\0';
    if (is_blank(line)) return 0;
    double time, height;
    switch (parse_row(p, line, &time, &height)) {
    case ROW_OK:
        return add_row(p, table, time, height);
    case ROW_NOT_FINITE:
        return fail(p, "expected two finite numbers 'time,y_ground', got '%.60s': a value is "
                    "non-finite (nan, inf or out of range)", line);
    default:
        if (p->line_number == 1 && is_header(p, line)) return 0;
        return fail(p, "expected two finite numbers 'time,y_ground', got '%.60s'; write each "
                    "row as two numbers with '.' decimals, separated by a comma", line);
    }
}

static int parse_lines(Parser *p, TerrainTable *table, const char *text, size_t size)
{
    size_t offset = size >= sizeof BOM && memcmp(text, BOM, sizeof BOM) == 0 ? sizeof BOM : 0;
    while (offset < size) {
        const char *start = text + offset;
        const char *newline = memchr(start, '\n', size - offset);
        const size_t length = newline ? (size_t)(newline - start) : size - offset;
        offset += length + (newline ? 1 : 0);
        p->line_number++;
        if (parse_line(p, table, start, length)) return 1;
    }
    return 0;
}

static uint64_t fnv1a(uint64_t hash, const void *bytes, size_t size)
{
    const unsigned char *b = bytes;
    for (size_t i = 0; i < size; i++) hash = (hash ^ b[i]) * 1099511628211ULL;
    return hash;
}

uint64_t terrain_table_checksum(const TerrainTable *table)
{
    const uint64_t rows = table->n;
    uint64_t hash = fnv1a(14695981039346656037ULL, &rows, sizeof rows);
    for (size_t i = 0; i < table->n; i++) {
        hash = fnv1a(hash, &table->time[i], sizeof(double));
        hash = fnv1a(hash, &table->height[i], sizeof(double));
    }
    return hash;
}

int terrain_table_parse(TerrainTable *table, const char *text, size_t size, const char *name,
                        AllocateZeroed allocate, Release release, char *message, size_t message_size)
{
    memset(table, 0, sizeof *table);
    Parser p = {.name = name, .allocate = allocate, .release = release,
                .message = message, .message_size = message_size};
    if (!number_locale_begin(&p.locale)) {
        snprintf(message, message_size, "terrain table '%s': out of memory", name);
        return 1;
    }
    int failed = parse_lines(&p, table, text, size);
    number_locale_end(&p.locale);
    if (!failed && table->n < 2) {
        snprintf(message, message_size, "terrain table '%s' has %zu data rows; at least 2 are needed",
                 name, table->n);
        failed = 1;
    }
    if (failed) terrain_table_free(table, release);
    else table->checksum = terrain_table_checksum(table);
    return failed;
}

/* ---- Files ------------------------------------------------------------------------------- */

#if defined(_WIN32)
#define MTIME_NANOSECONDS(info) 0
#elif defined(__APPLE__)
#define MTIME_NANOSECONDS(info) ((info)->st_mtimespec.tv_nsec)
#else
#define MTIME_NANOSECONDS(info) ((info)->st_mtim.tv_nsec)
#endif

static void stamp_from_stat(const struct stat *info, TerrainFileStamp *stamp)
{
    memset(stamp, 0, sizeof *stamp);
    stamp->device = (uint64_t)info->st_dev;
    stamp->inode = (uint64_t)info->st_ino;
    stamp->size = (int64_t)info->st_size;
    stamp->mtime_seconds = (int64_t)info->st_mtime;
    stamp->mtime_nanoseconds = (int64_t)MTIME_NANOSECONDS(info);
}

int terrain_file_stamp(const char *path, TerrainFileStamp *stamp)
{
    struct stat info;
    if (stat(path, &info) != 0) return -1;
    stamp_from_stat(&info, stamp);
    return 0;
}

int terrain_file_stamps_equal(const TerrainFileStamp *a, const TerrainFileStamp *b)
{
    return a->device == b->device && a->inode == b->inode && a->size == b->size
           && a->mtime_seconds == b->mtime_seconds && a->mtime_nanoseconds == b->mtime_nanoseconds;
}

/* Refuse what is not a plain file of bounded size: reading /dev/zero never ends. */
static int check_file(const char *path, const struct stat *info, char *message, size_t message_size)
{
    if ((info->st_mode & S_IFMT) != S_IFREG) {
        snprintf(message, message_size, "terrain table '%s' is not a regular file (a device, FIFO "
                 "or directory); give the path of a CSV file", path);
        return 1;
    }
    if (info->st_size > TERRAIN_TABLE_MAX_BYTES) {
        snprintf(message, message_size, "terrain table '%s' is %lld bytes, over the limit of %ld "
                 "MiB; give a table with fewer rows", path, (long long)info->st_size,
                 TERRAIN_TABLE_MAX_BYTES >> 20);
        return 1;
    }
    return 0;
}

static int cannot_open(const char *path, char *message, size_t message_size)
{
    snprintf(message, message_size, "cannot open terrain table '%s': %s", path, strerror(errno));
    return 1;
}

#ifdef _WIN32
/* No O_NONBLOCK here: stat first, so that only regular files are opened. */
static int read_file(const char *path, AllocateZeroed allocate, Release release, char **text,
                     size_t *size, struct stat *info, char *message, size_t message_size)
{
    if (stat(path, info) != 0) return cannot_open(path, message, message_size);
    if (check_file(path, info, message, message_size)) return 1;
    FILE *file = fopen(path, "rb");
    if (!file) return cannot_open(path, message, message_size);
    *text = allocate((size_t)info->st_size + 1, 1);
    if (!*text) {
        fclose(file);
        snprintf(message, message_size, "terrain table '%s': out of memory", path);
        return 1;
    }
    *size = fread(*text, 1, (size_t)info->st_size, file);
    const int failed = ferror(file);
    fclose(file);
    if (failed) {
        release(*text);
        *text = NULL;
        snprintf(message, message_size, "cannot read terrain table '%s'", path);
    }
    return failed;
}
#else
/* O_NONBLOCK: opening a FIFO without a writer must not block; fstat then refuses it. */
static int read_file(const char *path, AllocateZeroed allocate, Release release, char **text,
                     size_t *size, struct stat *info, char *message, size_t message_size)
{
    const int fd = open(path, O_RDONLY | O_NONBLOCK);
    if (fd < 0) return cannot_open(path, message, message_size);
    if (fstat(fd, info) != 0) {
        cannot_open(path, message, message_size);
        close(fd);
        return 1;
    }
    if (check_file(path, info, message, message_size)) {
        close(fd);
        return 1;
    }
    const size_t expected = (size_t)info->st_size;
    *text = allocate(expected + 1, 1);
    if (!*text) {
        close(fd);
        snprintf(message, message_size, "terrain table '%s': out of memory", path);
        return 1;
    }
    size_t got = 0;
    while (got < expected) {  /* a file that shrank meanwhile gives what is left */
        const ssize_t n = read(fd, *text + got, expected - got);
        if (n < 0 && errno == EINTR) continue;
        if (n < 0) {
            snprintf(message, message_size, "cannot read terrain table '%s': %s", path, strerror(errno));
            close(fd);
            release(*text);
            *text = NULL;
            return 1;
        }
        if (n == 0) break;
        got += (size_t)n;
    }
    close(fd);
    *size = got;
    return 0;
}
#endif

int terrain_table_load(TerrainTable *table, const char *path, AllocateZeroed allocate,
                       Release release, TerrainFileStamp *stamp, char *message, size_t message_size)
{
    memset(table, 0, sizeof *table);
    char *text = NULL;
    size_t size = 0;
    struct stat info;
    if (read_file(path, allocate, release, &text, &size, &info, message, message_size)) return 1;
    const int failed = terrain_table_parse(table, text, size, path, allocate, release, message,
                                           message_size);
    release(text);
    if (!failed && stamp) stamp_from_stat(&info, stamp);
    return failed;
}

void terrain_table_free(TerrainTable *table, Release release)
{
    release(table->time);
    release(table->height);
    memset(table, 0, sizeof *table);
}

/* Index i of the segment [time[i], time[i+1]) holding t, for time[0] <= t <= time[n-1]. */
static size_t find_segment(const TerrainTable *t, double time, size_t guess)
{
    size_t i = guess < t->n - 1 ? guess : t->n - 2;
    /* Integrators move a little forward or back, by a step or a few rows of the table: look
     * next door before bisecting. */
    for (int probe = 0; probe < 16; probe++) {
        if (time < t->time[i]) {
            if (i == 0) break;
            i--;
        } else if (time >= t->time[i + 1] && i + 2 < t->n) {
            i++;
        } else {
            return i;
        }
    }
    size_t lo = 0, hi = t->n - 1;  /* invariant: time[lo] <= time < time[hi], or time == time[n-1] */
    while (hi - lo > 1) {
        const size_t mid = lo + (hi - lo) / 2;
        if (time < t->time[mid]) hi = mid; else lo = mid;
    }
    return lo < t->n - 1 ? lo : t->n - 2;
}

double terrain_table_height(const TerrainTable *t, double time, size_t *cursor, double *slope)
{
    const size_t last = t->n - 1;
    if (time < t->time[0] || time > t->time[last]) {
        if (slope) *slope = 0.0;
        return time < t->time[0] ? t->height[0] : t->height[last];
    }
    const size_t i = find_segment(t, time, *cursor);
    *cursor = i;
    const double s = (t->height[i + 1] - t->height[i]) / (t->time[i + 1] - t->time[i]);
    if (slope) *slope = s;
    return t->height[i] + s * (time - t->time[i]);
}

double terrain_table_piece(const TerrainTable *t, double time, size_t *cursor, double *slope,
                           double *piece_end)
{
    const size_t last = t->n - 1;
    if (time < t->time[0] || time >= t->time[last]) {
        *slope = 0.0;
        *piece_end = time < t->time[0] ? t->time[0] : INFINITY;
        return time < t->time[0] ? t->height[0] : t->height[last];
    }
    const size_t i = find_segment(t, time, *cursor);
    *cursor = i;
    *piece_end = t->time[i + 1];
    *slope = (t->height[i + 1] - t->height[i]) / (t->time[i + 1] - t->time[i]);
    return t->height[i] + *slope * (time - t->time[i]);
}

void terrain_table_span(const TerrainTable *t, double t0, double t1, size_t *cursor, TerrainSpan *span)
{
    span->start = terrain_table_height(t, t0, cursor, NULL);
    /* the rows strictly after t0 and before t1 (the cursor is t0's segment), then t1 */
    size_t row = t0 < t->time[0] ? 0 : t0 >= t->time[t->n - 1] ? t->n : *cursor + 1;
    const size_t first = row;
    while (row < t->n && t->time[row] < t1) row++;
    if (row > first) *cursor = row - 1;            /* t1's segment, where the next span starts */
    span->end = terrain_table_height(t, t1, cursor, NULL);
    const double rise = (span->end - span->start) / (t1 - t0);
    double time = t0, height = span->start, below = 0.0, above = 0.0, integral = 0.0;
    for (size_t i = first; i < row; i++) {
        const double departure = t->height[i] - (span->start + rise * (t->time[i] - t0));
        below = departure < below ? departure : below;
        above = departure > above ? departure : above;
        integral += 0.5 * (height + t->height[i]) * (t->time[i] - time);
        time = t->time[i];
        height = t->height[i];
    }
    span->below = below;
    span->above = above;
    span->integral = integral + 0.5 * (height + span->end) * (t1 - time);
}
