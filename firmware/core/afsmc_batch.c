/* afsmc_batch.c - N independent controllers stepped in one call (campaigns on the host).
 *
 * A campaign runs hundreds of closed loops side by side; calling afsmc_step once per run and
 * control step through ctypes costs more than the step itself. afsmc_step_n is that loop in
 * C: element i is exactly afsmc_step(&cfg[i], &state[i], &in[i], &out[i]), in index order,
 * so run i's thrust words are bit-identical to the same controller stepped alone. It adds no
 * arithmetic of its own; the formats and the overflow contract are afsmc_step's, per element
 * (afsmc.h, firmware/RANGES.md). Not linked into the MCU images: the board steps one
 * controller. */
#include "afsmc/afsmc.h"

void afsmc_step_n(const afsmc_config_t *cfg, afsmc_state_t *state, const afsmc_input_t *in,
                  afsmc_output_t *out, uint32_t n)
{
    uint32_t i;
    for (i = 0u; i < n; ++i) {
        afsmc_step(&cfg[i], &state[i], &in[i], &out[i]);
    }
}
