/* sx_status.c -- the one function that turns a status code into a message. */
#include "satexp.h"

const char *sx_strerror(int status)
{
    switch (status) {
    case SX_OK: return "ok";
    case SX_E_NULL: return "a required pointer is NULL";
    case SX_E_PARAM: return "a parameter is out of its domain";
    case SX_E_SIZE: return "a buffer or dimension does not match the configuration";
    case SX_E_PLANT: return "unknown plant kind";
    case SX_E_LAW: return "tracking law unknown, or not available for this plant (it lacks the model the law needs)";
    case SX_E_DIVERGED: return "the simulation diverged (non-finite state or state beyond the bound)";
    case SX_E_STATE: return "call out of order: sx_sim_output must precede sx_sim_advance";
    case SX_E_ACTUATOR: return "unknown actuator kind";
    case SX_E_SENSOR: return "unknown sensor kind";
    default: return "unknown status code";
    }
}
