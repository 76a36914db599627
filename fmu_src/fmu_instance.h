/*
 * The FMU instance that every FMI version shares: life cycle, state machine, argument
 * and state checks, logging, terrain loading, variable access by value reference,
 * Co-Simulation steps, Model Exchange's states and events, and the FMU state. Free of FMI
 * headers: fmi2_functions.c and fmi3_functions.c translate their version's types and
 * calls into these, each function name given by the caller so that messages name the FMI
 * function the host called.
 */
#ifndef QUARTERBIKE_FMU_INSTANCE_H
#define QUARTERBIKE_FMU_INSTANCE_H

#include <stddef.h>
#include <stdint.h>

#include "fmu_state.h"

/* The values of fmi2Status and fmi3Status alike (each layer checks that). */
typedef enum { STATUS_OK, STATUS_WARNING, STATUS_DISCARD, STATUS_ERROR, STATUS_FATAL } Status;

/* The host's logger as the layer adapts it; layer is the layer's own data (see instance_new). */
typedef void (*InstanceLogger)(const void *layer, const char *instance_name, Status status,
                               const char *category, const char *message);

typedef struct Instance Instance;

/* NULL when refused (the reason went to the logger). layer_data (layer_size bytes) is
 * copied into the instance for the logger. resource is the resources directory as a file
 * URI (FMI 2.0) or, when resource_is_path, as a local path (FMI 3.0); it may be NULL. */
Instance *instance_new(Interface interface, const char *name, const char *resource,
                       int resource_is_path, int logging_on, InstanceLogger logger, AllocateZeroed allocate,
                       Release release, const void *layer_data, size_t layer_size);
void instance_free(Instance *in);
Interface instance_interface(const Instance *in);

/* Log through the host (errors and discards always, warnings when logging is on). */
void instance_log(Instance *in, Status status, const char *format, ...);

/* The entry check of every function: a non-null instance in an allowed phase, and
 * non-null arrays (count of them in arrays) when n > 0. */
int instance_check(Instance *in, const char *function, unsigned allowed, size_t n,
                   const void *const *arrays, size_t count);

Status instance_set_debug_logging(Instance *in, const char *function, int logging_on,
                                  size_t n, const char *const categories[]);
/* A stop time, when defined, may not come before the start time: computing past it is
 * refused (instance_do_step, instance_set_time). */
Status instance_setup(Instance *in, const char *function, int tolerance_defined, double tolerance,
                      double start_time, int stop_time_defined, double stop_time);
Status instance_enter_initialization(Instance *in, const char *function);
Status instance_exit_initialization(Instance *in, const char *function);
Status instance_terminate(Instance *in, const char *function);
Status instance_reset(Instance *in, const char *function);

/* Variables: Real (FMI 3.0 Float64), Integer (Int32) and String, by value reference. */
Status instance_set_reals(Instance *in, const char *function, const uint32_t vr[], size_t n,
                          const double value[]);
Status instance_get_reals(Instance *in, const char *function, const uint32_t vr[], size_t n,
                          double value[]);
Status instance_set_integers(Instance *in, const char *function, const uint32_t vr[], size_t n,
                             const int value[]);
Status instance_get_integers(Instance *in, const char *function, const uint32_t vr[], size_t n,
                             int value[]);
Status instance_set_strings(Instance *in, const char *function, const uint32_t vr[], size_t n,
                            const char *const value[]);
Status instance_get_strings(Instance *in, const char *function, const uint32_t vr[], size_t n,
                            const char *value[]);
/* No Boolean (or other) variables: any value reference is unknown. */
Status instance_no_variables(Instance *in, const char *function, unsigned allowed,
                             const uint32_t vr[], size_t n, const void *values);
Status instance_set_input_slopes(Instance *in, const char *function, const uint32_t vr[],
                                 size_t n, const int order[], const double value[]);
Status instance_unsupported(Instance *in, const char *function, const char *what);

/* Co-Simulation. A Model Exchange instance refuses the Co-Simulation functions: the
 * layers ask instance_co_simulation_only (1: refused and logged) for those the core does
 * not implement. */
int instance_co_simulation_only(Instance *in, const char *function);
Status instance_do_step(Instance *in, const char *function, double current_time, double step);
Status instance_last_successful_time(Instance *in, const char *function, double *time);
int instance_step_failed(const Instance *in);

/* Model Exchange. */
Status instance_set_time(Instance *in, const char *function, double time);
Status instance_set_states(Instance *in, const char *function, const double x[], size_t n);
Status instance_get_states(Instance *in, const char *function, double x[], size_t n);
Status instance_get_derivatives(Instance *in, const char *function, double der[], size_t n);
Status instance_get_event_indicators(Instance *in, const char *function, double z[], size_t n);
Status instance_get_nominals(Instance *in, const char *function, double x[], size_t n);
Status instance_enter_event_mode(Instance *in, const char *function);
Status instance_update_discrete_states(Instance *in, const char *function);
Status instance_enter_continuous_time_mode(Instance *in, const char *function);
/* *enter_event_mode: the zones changed without an event, an update is due (a step event). */
Status instance_completed_integrator_step(Instance *in, const char *function, int *enter_event_mode);

/* The FMU state: *state NULL makes a new one. */
Status instance_get_state(Instance *in, const char *function, void **state);
Status instance_set_state(Instance *in, const char *function, void *state);
Status instance_free_state(Instance *in, const char *function, void **state);
Status instance_state_size(Instance *in, const char *function, void *state, size_t *size);
Status instance_serialize_state(Instance *in, const char *function, void *state, uint8_t bytes[],
                                size_t size);
Status instance_deserialize_state(Instance *in, const char *function, const uint8_t bytes[],
                                  size_t size, void **state);

#endif
