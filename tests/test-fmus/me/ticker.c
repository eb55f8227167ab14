/* Ticker: no continuous state; y counts the time events at T, 2 T, 3 T, ... (nextEventTime),
 * as a sampled counter does. Stateless like the Reference FMUs' Stair, and like it built so
 * that every call of a state vector answers an error (fmi_me.c): an importer must not make
 * those calls when there is nothing to transfer.
 * vr: 0 y, 1 T. */
#include "model.h"

const char *MODEL_GUID = "{test-fmus-Ticker}";
const int MODEL_NX = 0, MODEL_NZ = 0;
/* C has no empty arrays; with MODEL_NX = 0 neither entry is read. */
const unsigned STATE_VR[] = {0}, DER_VR[] = {0};

void model_reset(Model *m) {
    for (int i = 0; i < NR; i++) m->r[i] = 0;
    m->r[1] = 0.5;
    m->count = 0;
}
void model_calc(Model *m) { m->r[0] = m->count; }
void model_indicators(Model *m, double *z) { (void)m; (void)z; }
void model_event(Model *m, EventOut *out, int initial) {
    if (!initial && m->time >= (m->count + 1) * m->r[1]) m->count++;
    out->next_defined = 1;
    out->next_time = (m->count + 1) * m->r[1];
    model_calc(m);
}
int model_step_event(Model *m) { (void)m; return 0; }
