/* bfnn-cosim FMU core: get, set, free, serialize and deserialize the FMU state (FMI 2 and FMI 3).
 *
 * Written and owned by the bfnn-cosim project. See core.h. An FMU state is a copy of the plain-data
 * BfnnState, allocated through the wrapper (the FMI 2 memory callbacks, malloc in FMI 3).
 */
#include "core.h"

#include <math.h>
#include <string.h>

/* Serialized layout: magic, layout hash of the model, size of BfnnState, then the BfnnState bytes. */
typedef struct {
    unsigned int magic;
    unsigned int layout;
    unsigned long long size;
} BfnnStateHeader;

static const char *FOREIGN = "it was not made by this FMU";

int bfnn_get_fmu_state(BfnnInstance *inst, void **state) {
    BfnnState *copy;
    if (state == NULL) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: the FMUstate argument is NULL.", inst->function);
        return BFNN_ERROR;
    }
    copy = (BfnnState *)*state;
    if (copy == NULL) copy = (BfnnState *)inst->alloc(inst->wrapper, sizeof(BfnnState));
    if (copy == NULL) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: out of memory.", inst->function);
        return BFNN_ERROR;
    }
    memcpy(copy, &inst->s, sizeof(BfnnState));
    *state = copy;
    return BFNN_OK;
}

/* 1 when the state was made by an FMU with this instantiation token (read from the state's first two
   fields, which every FMU of this project writes first, whatever its size). */
static int own_state(BfnnInstance *inst, const BfnnState *s) {
    if (s->magic == BFNN_STATE_MAGIC && strncmp(s->token, MODEL_TOKEN, BFNN_TOKEN_LEN) == 0) return 1;
    bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: the FMU state was made by another FMU (instantiation token "
             "%.*s, this FMU's is %s); it was not restored. Use a state of this FMU (%s).", inst->function,
             s->magic == BFNN_STATE_MAGIC ? BFNN_TOKEN_LEN : 1, s->magic == BFNN_STATE_MAGIC ? s->token : "?",
             MODEL_TOKEN, MODEL_IDENTIFIER_STR);
    return 0;
}

int bfnn_set_fmu_state(BfnnInstance *inst, const void *state) {
    if (state == NULL) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: the FMU state is NULL.", inst->function);
        return BFNN_ERROR;
    }
    if (!own_state(inst, (const BfnnState *)state)) return BFNN_ERROR;
    memcpy(&inst->s, state, sizeof(BfnnState));
    return BFNN_OK;
}

int bfnn_free_fmu_state(BfnnInstance *inst, void **state) {
    if (state == NULL) return BFNN_OK;
    if (*state) inst->dealloc(inst->wrapper, *state);
    *state = NULL;
    return BFNN_OK;
}

int bfnn_serialized_size(BfnnInstance *inst, const void *state, size_t *size) {
    (void)state;
    if (size == NULL) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: the size argument is NULL.", inst->function);
        return BFNN_ERROR;
    }
    *size = sizeof(BfnnStateHeader) + sizeof(BfnnState);
    return BFNN_OK;
}

int bfnn_serialize(BfnnInstance *inst, const void *state, unsigned char *buffer, size_t size) {
    BfnnStateHeader head;
    if (state == NULL || buffer == NULL || size < sizeof(head) + sizeof(BfnnState)) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: needs a state and a buffer of %lu bytes.", inst->function,
                 (unsigned long)(sizeof(head) + sizeof(BfnnState)));
        return BFNN_ERROR;
    }
    head.magic = BFNN_STATE_MAGIC;
    head.layout = MODEL_LAYOUT_HASH;
    head.size = sizeof(BfnnState);
    memcpy(buffer, &head, sizeof(head));
    memcpy(buffer + sizeof(head), state, sizeof(BfnnState));
    return BFNN_OK;
}

/* A deserialized state is data from outside: its mode, times, values and parameters are checked. */
static int valid_state(BfnnInstance *inst, const BfnnState *s) {
    int i;
    unsigned allowed = BFNN_MASK_ANY_BUT_FATAL;
    if (s->mode == 0 || (s->mode & (s->mode - 1)) != 0 || (s->mode & ~allowed) != 0) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: the serialized FMU state has an unknown mode %u (%s).",
                 inst->function, s->mode, FOREIGN);
        return 0;
    }
    if (!isfinite(s->r[0]) || !isfinite(s->start_time) || !isfinite(s->last_successful_time) ||
        (s->stop_time_defined && !isfinite(s->stop_time)) || !(s->h_next >= 0.0 && isfinite(s->h_next))) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: the serialized FMU state has a non-finite time "
                 "(time %g, startTime %g, lastSuccessfulTime %g) or step; it was not restored.", inst->function,
                 s->r[0], s->start_time, s->last_successful_time);
        return 0;
    }
    for (i = 0; i < MODEL_NT; i++) {
        if (!(s->hit_k[i] >= 0.0 && s->hit_k[i] <= 9007199254740992.0 && s->hit_k[i] == floor(s->hit_k[i]))) {
            bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: the serialized FMU state has a hit count %g that is "
                     "not a whole number >= 0; it was not restored.", inst->function, s->hit_k[i]);
            return 0;
        }
    }
    for (i = 0; i < MODEL_NR; i++) {
        int kind = bfnn_variable_kind(i);
        if (kind == BFNN_KIND_STATE || kind == BFNN_KIND_INPUT || kind == BFNN_KIND_FIXED ||
            kind == BFNN_KIND_TUNABLE || kind == BFNN_KIND_DISCRETE) {
            if (!isfinite(s->r[i])) {
                bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: the serialized FMU state has a non-finite value "
                         "%g of '%s'; it was not restored.", inst->function, s->r[i], bfnn_variable_name(i));
                return 0;
            }
        }
    }
    return bfnn_check_all_parameters(inst, s->r) == BFNN_OK;
}

int bfnn_deserialize(BfnnInstance *inst, const unsigned char *buffer, size_t size, void **state) {
    BfnnStateHeader head;
    BfnnState *copy;
    if (state == NULL) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: the FMUstate argument is NULL.", inst->function);
        return BFNN_ERROR;
    }
    if (buffer == NULL || size != sizeof(head) + sizeof(BfnnState)) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: Serialized FMU state has %lu bytes, expected %lu: %s.",
                 inst->function, (unsigned long)size, (unsigned long)(sizeof(head) + sizeof(BfnnState)), FOREIGN);
        return BFNN_ERROR;
    }
    memcpy(&head, buffer, sizeof(head));
    if (head.magic != BFNN_STATE_MAGIC || head.layout != MODEL_LAYOUT_HASH || head.size != sizeof(BfnnState)) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: Serialized FMU state: %s (%s).", inst->function, FOREIGN,
                 MODEL_IDENTIFIER_STR);
        return BFNN_ERROR;
    }
    copy = (BfnnState *)inst->alloc(inst->wrapper, sizeof(BfnnState));
    if (copy == NULL) {
        bfnn_log(inst, BFNN_ERROR, "logStatusError", "%s: out of memory.", inst->function);
        return BFNN_ERROR;
    }
    memcpy(copy, buffer + sizeof(head), sizeof(BfnnState));
    if (!own_state(inst, copy) || !valid_state(inst, copy)) {
        inst->dealloc(inst->wrapper, copy);
        return BFNN_ERROR;
    }
    if (*state) inst->dealloc(inst->wrapper, *state);
    *state = copy;
    return BFNN_OK;
}
