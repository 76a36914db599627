/* Fuzz target: the terrain-table parser, with the invariants an accepted table must hold. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "terrain_table.h"

static void violated(const char *rule, size_t row)
{
    fprintf(stderr, "fuzz_terrain_table: %s (row %zu)\n", rule, row);
    abort();
}

static void check_accepted(const TerrainTable *t)
{
    if (t->n < 2) violated("fewer than 2 rows accepted", t->n);
    if (t->checksum != terrain_table_checksum(t)) violated("checksum not filled in", 0);
    for (size_t i = 0; i < t->n; i++) {
        if (!isfinite(t->time[i]) || !isfinite(t->height[i])) violated("non-finite value", i);
        if (i > 0 && !(t->time[i] > t->time[i - 1])) violated("time does not increase", i);
    }
    /* Interpolation stays finite inside, at and beyond every breakpoint. */
    size_t cursor = 0;
    for (size_t i = 0; i + 1 < t->n; i++) {
        const double probes[] = {t->time[i], 0.5 * t->time[i] + 0.5 * t->time[i + 1]};
        for (int k = 0; k < 2; k++) {
            double slope;
            const double height = terrain_table_height(t, probes[k], &cursor, &slope);
            if (!isfinite(height) || !isfinite(slope)) violated("non-finite interpolation", i);
        }
    }
    double slope;
    if (!isfinite(terrain_table_height(t, t->time[t->n - 1] + 1.0, &cursor, &slope)))
        violated("non-finite height after the end", t->n);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    TerrainTable table;
    char message[512];
    message[0] = '\0';
    if (terrain_table_parse(&table, (const char *)data, size, "fuzz", calloc, free, message,
                            sizeof message) == 0) {
        check_accepted(&table);
        terrain_table_free(&table, free);
    } else {
        if (table.n || table.time || table.height) violated("a refused table is not empty", table.n);
        if (strncmp(message, "terrain table 'fuzz'", 20) != 0) violated("message does not name the table", 0);
    }
    return 0;
}
