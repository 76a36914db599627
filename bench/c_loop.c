/*
 * The scoring loop without the FMI layer: the same model, integrator and terrain code as
 * the FMU, called directly from C. It is the speed limit the FMU driver is measured against.
 * Usage: c_loop RTOL SOLVER_VERSION POINTS DURATION TABLE... ; prints "seconds_per_point mean_gf
 * mean_rc steps".
 */
#define _POSIX_C_SOURCE 199309L  /* clock_gettime */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "simulation.h"

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

int main(int argc, char **argv)
{
    if (argc < 6) {
        fprintf(stderr, "usage: %s RTOL SOLVER_VERSION POINTS DURATION TABLE...\n", argv[0]);
        return 2;
    }
    const double rtol = atof(argv[1]), duration = atof(argv[4]);
    const int version = atoi(argv[2]), points = atoi(argv[3]), n_tables = argc - 5;
    TerrainTable *tables = calloc(n_tables, sizeof *tables);
    char message[1024];
    for (int i = 0; i < n_tables; i++) {
        if (terrain_table_load(&tables[i], argv[5 + i], calloc, free, NULL, message, sizeof message)) {
            fprintf(stderr, "%s\n", message);
            return 1;
        }
    }
    double gf = 0.0, rc = 0.0;
    long steps = 0;
    const double started = now();
    for (int point = 0; point < points; point++) {
        gf = rc = 0.0;
        steps = 0;
        for (int i = 0; i < n_tables; i++) {
            Simulation sim = {0};
            parameters_set_defaults(&sim.p);  /* the paper's default design */
            sim.p.solver_version = version;
            sim.rtol = rtol;
            sim.table = &tables[i];
            if (simulation_start(&sim, 0.0) || simulation_advance(&sim, duration) != DOPRI5_OK) {
                fprintf(stderr, "run %d failed\n", i);
                return 1;
            }
            Outputs out;
            simulation_outputs(&sim, &out);
            gf += out.int_gap / duration / n_tables;
            rc += sqrt(out.int_a1_sq / duration) / n_tables;
            steps += out.n_steps + out.n_rejected;
        }
    }
    printf("%.9g %.17g %.17g %ld\n", (now() - started) / points, gf, rc, steps);
    for (int i = 0; i < n_tables; i++) terrain_table_free(&tables[i], free);
    free(tables);
    return 0;
}
