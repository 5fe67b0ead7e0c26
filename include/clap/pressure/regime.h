/* Contact regime decoder, eq. (1) of the paper. Plain C99 so that the same
 * function is compiled into the pressure-board firmware (avr-gcc), the host
 * reader and the simulator: the three can never disagree about eq. (1).
 *
 * Voltages are integer microvolts so that every platform computes the same
 * answer bit for bit (no float on the AVR, no rounding drift on the host).
 *
 *   c_t = sealed   if v_t <  tau_l
 *         leaking  if tau_l <= v_t < tau_h
 *         open     if v_t >= tau_h
 *
 * tau_l and tau_h are a characterisation of the pneumatic circuit (pump, cup,
 * tube), not of a task; the paper's values are the defaults. */
#ifndef CLAP_PRESSURE_REGIME_H_
#define CLAP_PRESSURE_REGIME_H_

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Wire values are fixed: they travel in frames and are stored in datasets. */
typedef enum {
  CLAP_REGIME_SEALED = 0,  /* no air moves: the line sits at the pump's vacuum limit */
  CLAP_REGIME_LEAKING = 1, /* energised, not sealed: air flows through the leak */
  CLAP_REGIME_OPEN = 2,    /* open to atmosphere: the line reads ambient */
  CLAP_REGIME_UNKNOWN = 3  /* no trustworthy reading (stale, rail, CRC burst); never "held" */
} clap_regime;

typedef struct {
  int32_t tau_low_uv;  /* tau_l in microvolts; paper: 0.01 V */
  int32_t tau_high_uv; /* tau_h in microvolts; paper: 0.22 V */
} clap_thresholds;

#define CLAP_TAU_LOW_UV_DEFAULT 10000
#define CLAP_TAU_HIGH_UV_DEFAULT 220000

static inline clap_thresholds clap_default_thresholds(void) {
  clap_thresholds t;
  t.tau_low_uv = CLAP_TAU_LOW_UV_DEFAULT;
  t.tau_high_uv = CLAP_TAU_HIGH_UV_DEFAULT;
  return t;
}

/* A pair is usable only if 0 < tau_l < tau_h. */
static inline int clap_thresholds_valid(const clap_thresholds* t) {
  return t->tau_low_uv > 0 && t->tau_low_uv < t->tau_high_uv;
}

/* eq. (1). */
static inline clap_regime clap_classify_uv(int32_t v_uv, const clap_thresholds* t) {
  if (v_uv < t->tau_low_uv) return CLAP_REGIME_SEALED;
  if (v_uv < t->tau_high_uv) return CLAP_REGIME_LEAKING;
  return CLAP_REGIME_OPEN;
}

/* h_t = 1[c_t = sealed]; unknown is never held. */
static inline int clap_regime_held(clap_regime r) { return r == CLAP_REGIME_SEALED; }

#ifdef __cplusplus
}
#endif

#endif /* CLAP_PRESSURE_REGIME_H_ */
