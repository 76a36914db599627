/*
 * Tabulated terrain: a CSV table "time,y_ground" read once and interpolated linearly.
 * Outside the table the end values are held.
 */
#ifndef QUARTERBIKE_TERRAIN_TABLE_H
#define QUARTERBIKE_TERRAIN_TABLE_H

#include <stddef.h>
#include <stdint.h>

typedef void *(*AllocateZeroed)(size_t count, size_t size);  /* calloc-shaped */
typedef void (*Release)(void *pointer);

typedef struct {
    size_t n;          /* rows, at least 2 */
    double *time;      /* strictly increasing, s */
    double *height;    /* m */
    uint64_t checksum; /* of the parsed rows: identifies the table a saved FMU state belongs to */
} TerrainTable;

/* Parse the file at path. Returns 0 on success; otherwise fills message with the
 * problem, naming the file and line, and leaves table empty. */
int terrain_table_load(TerrainTable *table, const char *path, AllocateZeroed allocate,
                       Release release, char *message, size_t message_size);

void terrain_table_free(TerrainTable *table, Release release);

/* Height at time t and the slope of the segment in use. cursor remembers the last
 * segment so that a forward-moving time costs O(1). */
double terrain_table_height(const TerrainTable *table, double t, size_t *cursor, double *slope);

#endif
