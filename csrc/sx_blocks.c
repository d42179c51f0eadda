/* sx_blocks.c -- the one place that maps each public block kind to its
 * private table of operations.  Each switch names every enumerator and has
 * no default, so -Wswitch-enum makes a kind without a table a compile error. */
#include "sx_internal.h"

extern const sx_plant_ops sx_plant_pendulum_ops;  /* sx_plant_pendulum.c */
extern const sx_plant_ops sx_plant_twolink_ops;   /* sx_plant_twolink.c */
extern const sx_plant_ops sx_plant_flexible_ops;  /* sx_plant_flexible.c */
extern const sx_plant_ops sx_plant_flexible_arm_ops; /* sx_plant_flexible_arm.c */
extern const sx_law_ops sx_law_brunovsky_ops;     /* sx_law_brunovsky.c */
extern const sx_law_ops sx_law_lagrange_ops;      /* sx_law_lagrange.c */
extern const sx_law_ops sx_law_pid_ops;           /* sx_law_pid.c */
extern const sx_actuator_ops sx_actuator_saturation_ops; /* sx_actuator.c */
extern const sx_actuator_ops sx_actuator_deadzone_ops;   /* sx_actuator.c */
extern const sx_actuator_ops sx_actuator_backlash_ops;   /* sx_actuator.c */
extern const sx_actuator_ops sx_actuator_rate_limit_ops; /* sx_actuator.c */
extern const sx_actuator_ops sx_actuator_lock_ops;       /* sx_actuator.c */
extern const sx_sensor_ops sx_sensor_none_ops;           /* sx_sensor.c */
extern const sx_sensor_ops sx_sensor_white_ops;          /* sx_sensor.c */
extern const sx_sensor_ops sx_sensor_bandlimited_ops;    /* sx_sensor.c */

const sx_plant_ops *sx_plant_lookup(int kind)
{
    switch ((sx_plant_kind)kind) {
    case SX_PLANT_PENDULUM: return &sx_plant_pendulum_ops;
    case SX_PLANT_TWOLINK: return &sx_plant_twolink_ops;
    case SX_PLANT_FLEXIBLE: return &sx_plant_flexible_ops;
    case SX_PLANT_FLEXIBLE_ARM: return &sx_plant_flexible_arm_ops;
    }
    return NULL;
}

const sx_law_ops *sx_law_lookup(int kind)
{
    switch ((sx_law_kind)kind) {
    case SX_LAW_BRUNOVSKY: return &sx_law_brunovsky_ops;
    case SX_LAW_LAGRANGE: return &sx_law_lagrange_ops;
    case SX_LAW_PID: return &sx_law_pid_ops;
    }
    return NULL;
}

const sx_actuator_ops *sx_actuator_lookup(int kind)
{
    switch ((sx_actuator_kind)kind) {
    case SX_ACT_SATURATION: return &sx_actuator_saturation_ops;
    case SX_ACT_DEADZONE: return &sx_actuator_deadzone_ops;
    case SX_ACT_BACKLASH: return &sx_actuator_backlash_ops;
    case SX_ACT_RATE_LIMIT: return &sx_actuator_rate_limit_ops;
    case SX_ACT_LOCK_IN_PLACE: return &sx_actuator_lock_ops;
    }
    return NULL;
}

const sx_sensor_ops *sx_sensor_lookup(int kind)
{
    switch ((sx_sensor_kind)kind) {
    case SX_SENSOR_NONE: return &sx_sensor_none_ops;
    case SX_SENSOR_WHITE: return &sx_sensor_white_ops;
    case SX_SENSOR_BANDLIMITED: return &sx_sensor_bandlimited_ops;
    }
    return NULL;
}
