/* afsmc_internal.h - what the step (afsmc.c) and the configure-time code (afsmc_config.c)
 * share: the bounds the step clamps at and afsmc_configure's checks and bisections are
 * written against. Private to firmware/core. One definition, so that the configure-time
 * bounds on |z'| are found against the very bound the step clamps to. */
#ifndef AFSMC_INTERNAL_H
#define AFSMC_INTERNAL_H

#include <stdint.h>

#define F16_LIM ((int64_t)1 << 47)         /* force terms in uN Q16: [-2^47, 2^47) */
#define Q4_TO_Q8 16                        /* um/s Q4 -> Q8 (phi, centres, s_q4) */

#endif /* AFSMC_INTERNAL_H */
