#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "terrain_table.h"

/* Parse "number , number" with optional blanks; 1 on success. */
static int parse_row(const char *line, double *time, double *height)
{
    char *end;
    errno = 0;
    *time = strtod(line, &end);
    if (end == line || errno == ERANGE) return 0;
    while (isspace((unsigned char)*end)) end++;
    if (*end != ',') return 0;
    const char *second = end + 1;
    *height = strtod(second, &end);
    if (end == second || errno == ERANGE) return 0;
    while (isspace((unsigned char)*end)) end++;
    return *end == '\0' && isfinite(*time) && isfinite(*height);
}

static int is_blank(const char *line)
{
    while (isspace((unsigned char)*line)) line++;
    return *line == '\0';
}

/* Append a row, doubling the arrays as needed. */
static int append_row(TerrainTable *t, size_t *capacity, double time, double height,
                      AllocateZeroed allocate, Release release)
{
    if (t->n == *capacity) {
        const size_t grown = *capacity ? 2 * *capacity : 1024;
        double *new_time = allocate(grown, sizeof(double));
        double *new_height = allocate(grown, sizeof(double));
        if (!new_time || !new_height) {
            release(new_time);
            release(new_height);
            return 0;
        }
        if (t->n) {
            memcpy(new_time, t->time, t->n * sizeof(double));
            memcpy(new_height, t->height, t->n * sizeof(double));
        }
        release(t->time);
        release(t->height);
        t->time = new_time;
        t->height = new_height;
        *capacity = grown;
    }
    t->time[t->n] = time;
    t->height[t->n] = height;
    t->n++;
    return 1;
}

int terrain_table_load(TerrainTable *table, const char *path, AllocateZeroed allocate,
                       Release release, char *message, size_t message_size)
{
    memset(table, 0, sizeof *table);
    FILE *file = fopen(path, "r");
    if (!file) {
        snprintf(message, message_size, "cannot open terrain table '%s': %s", path, strerror(errno));
        return 1;
    }
    char line[512];
    size_t capacity = 0, line_number = 0;
    int failed = 0;
    while (!failed && fgets(line, sizeof line, file)) {
        line_number++;
        const size_t length = strlen(line);
        if (length == sizeof line - 1 && line[length - 1] != '\n' && !feof(file)) {
            snprintf(message, message_size, "terrain table '%s' line %zu: line too long", path, line_number);
            failed = 1;
            break;
        }
        line[strcspn(line, "\r\n")] = '\0';
        if (is_blank(line)) continue;
        double time, height;
        if (!parse_row(line, &time, &height)) {
            if (table->n == 0 && line_number == 1 && !isdigit((unsigned char)line[0])
                && line[0] != '-' && line[0] != '+' && line[0] != '.') {
                continue;  /* a header line such as "time,y_ground" */
            }
            snprintf(message, message_size,
                     "terrain table '%s' line %zu: expected two finite numbers 'time,y_ground', got '%.60s'",
                     path, line_number, line);
            failed = 1;
        } else if (table->n > 0 && !(time > table->time[table->n - 1])) {
            snprintf(message, message_size,
                     "terrain table '%s' line %zu: time %g does not increase (previous %g)",
                     path, line_number, time, table->time[table->n - 1]);
            failed = 1;
        } else if (!append_row(table, &capacity, time, height, allocate, release)) {
            snprintf(message, message_size, "terrain table '%s': out of memory", path);
            failed = 1;
        }
    }
    fclose(file);
    if (!failed && table->n < 2) {
        snprintf(message, message_size, "terrain table '%s' has %zu data rows; at least 2 are needed",
                 path, table->n);
        failed = 1;
    }
    if (failed) terrain_table_free(table, release);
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
    /* Integrators move a little forward or back: look next door before bisecting. */
    for (int probe = 0; probe < 4; probe++) {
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
