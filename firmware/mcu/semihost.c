/* ARM semihosting calls (see semihost.h). The operation number goes in r0, a pointer to the
 * argument block in r1, the result comes back in r0. */
#include "semihost.h"

#define SYS_OPEN 0x01u
#define SYS_CLOSE 0x02u
#define SYS_WRITE0 0x04u
#define SYS_WRITE 0x05u
#define SYS_READ 0x06u
#define SYS_GET_CMDLINE 0x15u
#define SYS_EXIT_EXTENDED 0x20u
#define ADP_STOPPED_APPLICATION_EXIT 0x20026u

static uint32_t sh_call(uint32_t op, const void *arg)
{
    register uint32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

static size_t sh_strlen(const char *s)
{
    size_t n = 0u;
    while (s[n] != '\0') {
        n++;
    }
    return n;
}

void sh_write0(const char *s)
{
    (void)sh_call(SYS_WRITE0, s);
}

int32_t sh_open(const char *path, uint32_t mode)
{
    uint32_t block[3];
    block[0] = (uint32_t)(uintptr_t)path;
    block[1] = mode;
    block[2] = (uint32_t)sh_strlen(path);
    return (int32_t)sh_call(SYS_OPEN, block);
}

size_t sh_read(int32_t handle, void *buf, size_t len)
{
    uint32_t block[3];
    block[0] = (uint32_t)handle;
    block[1] = (uint32_t)(uintptr_t)buf;
    block[2] = (uint32_t)len;
    /* SYS_READ returns the number of bytes NOT read. */
    uint32_t left = sh_call(SYS_READ, block);
    return (left > len) ? 0u : len - (size_t)left;
}

int32_t sh_write(int32_t handle, const void *buf, size_t len)
{
    uint32_t block[3];
    block[0] = (uint32_t)handle;
    block[1] = (uint32_t)(uintptr_t)buf;
    block[2] = (uint32_t)len;
    return (int32_t)sh_call(SYS_WRITE, block);
}

int32_t sh_close(int32_t handle)
{
    uint32_t block[1];
    block[0] = (uint32_t)handle;
    return (int32_t)sh_call(SYS_CLOSE, block);
}

int32_t sh_get_cmdline(char *buf, size_t len)
{
    uint32_t block[2];
    block[0] = (uint32_t)(uintptr_t)buf;
    block[1] = (uint32_t)len;
    return (int32_t)sh_call(SYS_GET_CMDLINE, block);
}

void sh_exit(int32_t status)
{
    uint32_t block[2];
    block[0] = ADP_STOPPED_APPLICATION_EXIT;
    block[1] = (uint32_t)status;
    (void)sh_call(SYS_EXIT_EXTENDED, block);
    for (;;) {
    }
}
