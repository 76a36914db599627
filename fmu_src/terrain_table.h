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

/* Files larger than this are refused unread (a 10 s table at 1 ms is about 200 kB). */
#define TERRAIN_TABLE_MAX_BYTES (64L * 1024 * 1024)

/* What identifies a version of a file on disk: a table is re-read when this changes. */
typedef struct {
    uint64_t device, inode;
    int64_t size;
    int64_t mtime_seconds, mtime_nanoseconds;  /* nanoseconds are 0 where unavailable */
} TerrainFileStamp;

/* Parse size bytes of CSV text "time,y_ground" (not NUL-terminated; NUL bytes are an
 * error), numbers in the C locale whatever the host's. name appears in messages.
 * Returns 0 on success; otherwise fills message with the problem, naming the table and
 * line, and leaves table empty. */
int terrain_table_parse(TerrainTable *table, const char *text, size_t size, const char *name,
                        AllocateZeroed allocate, Release release, char *message, size_t message_size);

/* Parse the regular file at path (devices, FIFOs, directories and files over
 * TERRAIN_TABLE_MAX_BYTES are refused), as terrain_table_parse otherwise. When stamp is
 * not NULL it receives the stamp of the file version that was read. */
int terrain_table_load(TerrainTable *table, const char *path, AllocateZeroed allocate,
                       Release release, TerrainFileStamp *stamp, char *message, size_t message_size);

/* The file's current stamp: 0 on success, -1 if it cannot be stat'ed. */
int terrain_file_stamp(const char *path, TerrainFileStamp *stamp);
int terrain_file_stamps_equal(const TerrainFileStamp *a, const TerrainFileStamp *b);

/* FNV-1a over the row count and the bytes of the parsed doubles, as load fills it in. */
uint64_t terrain_table_checksum(const TerrainTable *table);

void terrain_table_free(TerrainTable *table, Release release);

/* Height at time t and the slope of the segment in use. cursor remembers the last
 * segment so that a forward-moving time costs O(1). */
double terrain_table_height(const TerrainTable *table, double t, size_t *cursor, double *slope);

/* Height at time t, the slope there and where that linear piece ends (the next row's time;
 * +infinity after the last row, where the last height is held). */
double terrain_table_piece(const TerrainTable *table, double t, size_t *cursor, double *slope,
                           double *piece_end);

/* The table over [t0, t1], against its chord, the line from its height at t0 to its height
 * at t1: the heights at both ends, the least and greatest departure from the chord (<= 0
 * and >= 0) and the integral (linear between rows, the end heights held outside). */
typedef struct {
    double start, end, below, above, integral;
} TerrainSpan;

void terrain_table_span(const TerrainTable *table, double t0, double t1, size_t *cursor,
                        TerrainSpan *span);

#endif
