/* runner_io.h over ARM semihosting. The command line comes from SYS_GET_CMDLINE
 * (qemu -semihosting-config arg=PROG,arg=IN,arg=OUT) and is split at spaces in place. */
#include "runner_io.h"

#include "runner.h"
#include "semihost.h"

static char cmdline[1024]; /* room for two long absolute paths */

int32_t io_args(int argc, char **argv, const char **in_path, const char **out_path)
{
    const char *words[3] = {NULL, NULL, NULL};
    size_t n = 0u;
    int in_word = 0;
    (void)argc;
    (void)argv;
    if (sh_get_cmdline(cmdline, sizeof cmdline) != 0) {
        return -1;
    }
    for (size_t i = 0u; cmdline[i] != '\0'; i++) {
        if (cmdline[i] == ' ') {
            cmdline[i] = '\0';
            in_word = 0;
        } else if (in_word == 0) {
            in_word = 1;
            if (n < 3u) {
                words[n] = &cmdline[i];
            }
            n++;
        }
    }
    if (n != 3u) {
        return -1;
    }
    *in_path = words[1];
    *out_path = words[2];
    return 0;
}

int32_t io_open_read(const char *path)
{
    return sh_open(path, SH_MODE_RB);
}

int32_t io_open_write(const char *path)
{
    return sh_open(path, SH_MODE_WB);
}

size_t io_read(int32_t handle, uint8_t *buf, size_t len)
{
    return sh_read(handle, buf, len);
}

int32_t io_write(int32_t handle, const uint8_t *buf, size_t len)
{
    return sh_write(handle, buf, len);
}

void io_close(int32_t handle)
{
    (void)sh_close(handle);
}

void io_puts(const char *s)
{
    sh_write0(s);
}

int main(void);

int main(void)
{
    return runner_main(0, NULL);
}
