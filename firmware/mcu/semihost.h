/* ARM semihosting, called directly with BKPT 0xAB (Thumb, M-profile). No libc, no printf,
 * no heap: each call is one trap into the debugger (here QEMU, -semihosting-config
 * enable=on,target=native). Only the operations the MCU images need. */
#ifndef AFSMC_MCU_SEMIHOST_H
#define AFSMC_MCU_SEMIHOST_H

#include <stddef.h>
#include <stdint.h>

/* Open modes of SYS_OPEN (fopen equivalents): binary read, binary write (truncate). */
#define SH_MODE_RB 1u
#define SH_MODE_WB 5u

/* Writes a NUL-terminated string to the debugger console (SYS_WRITE0). */
void sh_write0(const char *s);
/* Opens a host file; returns a handle >= 0, or -1 on error (SYS_OPEN). */
int32_t sh_open(const char *path, uint32_t mode);
/* Reads up to len bytes; returns the number of bytes read (SYS_READ). */
size_t sh_read(int32_t handle, void *buf, size_t len);
/* Writes len bytes; returns 0 when all were written (SYS_WRITE). */
int32_t sh_write(int32_t handle, const void *buf, size_t len);
int32_t sh_close(int32_t handle);
/* Copies the command line given with -semihosting-config arg=... into buf (NUL-terminated);
 * returns 0 on success (SYS_GET_CMDLINE). */
int32_t sh_get_cmdline(char *buf, size_t len);
/* Ends the program; QEMU exits with `status` (SYS_EXIT_EXTENDED, ADP_Stopped_ApplicationExit). */
void sh_exit(int32_t status) __attribute__((noreturn));

#endif
