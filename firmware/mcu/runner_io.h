/* The few I/O operations the golden-vector runner needs, with two implementations built from
 * the same runner.c: io_semihost.c (Cortex-M under QEMU, ARM semihosting) and io_host.c (the
 * host build, stdio). Files are opened by name; handles are small non-negative integers. */
#ifndef AFSMC_MCU_RUNNER_IO_H
#define AFSMC_MCU_RUNNER_IO_H

#include <stddef.h>
#include <stdint.h>

/* Fills in_path/out_path from the command line (argv[1], argv[2]); returns 0 on success. */
int32_t io_args(int argc, char **argv, const char **in_path, const char **out_path);
int32_t io_open_read(const char *path);   /* handle >= 0, or -1 */
int32_t io_open_write(const char *path);  /* handle >= 0, or -1 */
size_t io_read(int32_t handle, uint8_t *buf, size_t len);          /* bytes read */
int32_t io_write(int32_t handle, const uint8_t *buf, size_t len);  /* 0 when all written */
void io_close(int32_t handle);
void io_puts(const char *s);              /* console text */

#endif
