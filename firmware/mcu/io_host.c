/* runner_io.h over stdio, for the host build of the golden-vector runner. */
#include "runner_io.h"

#include <stdio.h>

#include "runner.h"

#define IO_MAX_FILES 4

static FILE *files[IO_MAX_FILES];

int32_t io_args(int argc, char **argv, const char **in_path, const char **out_path)
{
    if (argc != 3) {
        return -1;
    }
    *in_path = argv[1];
    *out_path = argv[2];
    return 0;
}

static int32_t io_open(const char *path, const char *mode)
{
    for (int32_t h = 0; h < IO_MAX_FILES; h++) {
        if (files[h] == NULL) {
            files[h] = fopen(path, mode);
            return files[h] == NULL ? -1 : h;
        }
    }
    return -1;
}

int32_t io_open_read(const char *path)
{
    return io_open(path, "rb");
}

int32_t io_open_write(const char *path)
{
    return io_open(path, "wb");
}

size_t io_read(int32_t handle, uint8_t *buf, size_t len)
{
    return fread(buf, 1u, len, files[handle]);
}

int32_t io_write(int32_t handle, const uint8_t *buf, size_t len)
{
    return fwrite(buf, 1u, len, files[handle]) == len ? 0 : -1;
}

void io_close(int32_t handle)
{
    (void)fclose(files[handle]);
    files[handle] = NULL;
}

void io_puts(const char *s)
{
    (void)fputs(s, stdout);
}

int main(int argc, char **argv)
{
    return runner_main(argc, argv);
}
