/*
 * The FMU state: what fmi2GetFMUstate saves, its byte form for fmi2SerializeFMUstate,
 * and the checks that make a restored state safe to run. Independent of the FMI
 * instance; fmi2_cosim.c joins it to the instance and its logger.
 */
#ifndef QUARTERBIKE_FMU_STATE_H
#define QUARTERBIKE_FMU_STATE_H

#include <limits.h>
#include <stddef.h>
#include <stdint.h>

#include "model_exchange.h"
#include "simulation.h"

/* The FMI states of both interfaces (FMI 2.0 and 3.0 name them alike), as bits so that
 * each function names the set it allows. Step complete is FMI 3.0's Step Mode. */
typedef enum {
    PHASE_INSTANTIATED = 1 << 0,
    PHASE_INITIALIZATION = 1 << 1,
    PHASE_STEP_COMPLETE = 1 << 2,       /* Co-Simulation */
    PHASE_STEP_FAILED = 1 << 3,         /* Co-Simulation, after a discarded step */
    PHASE_TERMINATED = 1 << 4,
    PHASE_ERROR = 1 << 5,
    PHASE_EVENT_MODE = 1 << 6,          /* Model Exchange */
    PHASE_CONTINUOUS_TIME = 1 << 7      /* Model Exchange */
} Phase;

#define ANY_PHASE (PHASE_INSTANTIATED | PHASE_INITIALIZATION | PHASE_STEP_COMPLETE | \
                   PHASE_STEP_FAILED | PHASE_TERMINATED | PHASE_ERROR | PHASE_EVENT_MODE | \
                   PHASE_CONTINUOUS_TIME)
/* The phases after a start that only one interface has. */
#define CO_SIMULATION_PHASES (PHASE_STEP_COMPLETE | PHASE_STEP_FAILED)
#define MODEL_EXCHANGE_PHASES (PHASE_EVENT_MODE | PHASE_CONTINUOUS_TIME)

typedef enum { INTERFACE_CO_SIMULATION = 1, INTERFACE_MODEL_EXCHANGE = 2 } Interface;
#define AFTER_INSTANTIATION (ANY_PHASE & ~PHASE_INSTANTIATED)
#define BEFORE_START (PHASE_INSTANTIATED | PHASE_INITIALIZATION)

/* The part of an instance that fmi2GetFMUstate saves. */
typedef struct {
    Phase phase;
    Simulation sim;         /* Co-Simulation's run; its start is Model Exchange's too */
    double start_time;
    int stop_time_defined;  /* fmi2SetupExperiment's (fmi3EnterInitializationMode's) stop time */
    double stop_time;
    int started;            /* sim and me hold the initial state for the current parameters */
    Interface interface;    /* of the instance that saved it */
    MeRun me;               /* Model Exchange's run (the host integrates it) */
} Snapshot;

/* Which terrain table a state was saved with: the table itself stays with the instance.
 * name_hash is the FNV-1a 64 hash of terrain_file (the parameter's text) at the save:
 * a state restores only where terrain_file names the same table (docs/fmi.md). */
typedef struct {
    int in_use;
    uint64_t checksum;
    uint64_t rows;
    uint64_t name_hash;
} TableIdentity;

/* The in-memory FMU state handed to the host. magic tells a live state from anything
 * else; owner is the instance whose allocator made it. */
typedef struct {
    uint64_t magic;
    const void *owner;
    Snapshot snapshot;      /* snapshot.sim.table is always NULL here */
    TableIdentity table;
} SavedState;

#define FMU_STATE_MAGIC UINT64_C(0x5142464d55535431)   /* "QBFMUST1" */

/* Fill saved from the instance's snapshot (whose sim.table, if set, is the table in use)
 * and its terrain_file. */
void fmu_state_capture(SavedState *saved, const Snapshot *snapshot, const char *terrain_file,
                       const void *owner);

/* 0 when saved is a valid state for this build, else fills problem with the reason. */
int fmu_state_validate(const SavedState *saved, char *problem, size_t problem_size);

/* 0 when the state's table (if any) is the table loaded in the instance (NULL: none) and
 * the state was saved with the instance's terrain_file. */
int fmu_state_table_matches(const TableIdentity *saved, const TerrainTable *loaded,
                            const char *terrain_file, char *problem, size_t problem_size);

/* The most a restored counter (integrator steps, ride-event entries) may be: 2^53, which
 * no run reaches (a step per nanosecond for 104 days) and far enough below LONG_MAX
 * (2^63 - 1) that counting on from it cannot overflow; where long has 32 bits, half of
 * LONG_MAX. */
#define FMU_STATE_COUNTER_CEILING \
    ((long long)LONG_MAX < (1LL << 53) ? (long long)LONG_MAX / 2 : (1LL << 53))

/* The byte form: its size is fixed for a build. */
size_t fmu_state_serialized_size(void);
void fmu_state_serialize(const SavedState *saved, uint8_t *bytes);

/* Decode and validate; 0 on success (saved then has the magic, owner NULL).
 * On failure saved is untouched. */
int fmu_state_deserialize(const uint8_t *bytes, size_t size, SavedState *saved,
                          char *problem, size_t problem_size);

/* Rewrite the trailing checksum after the other bytes changed (tests and fuzzing use it
 * to reach the field checks behind the checksum). */
void fmu_state_reseal(uint8_t *bytes, size_t size);

#endif
