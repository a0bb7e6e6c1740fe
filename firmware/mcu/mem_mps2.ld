/* MPS2 AN385 (Cortex-M3) and AN386 (Cortex-M4) under QEMU: 4 MiB SSRAM1 at 0 holds the
 * image, SSRAM2/3 at 0x20000000 the data. Only 256 KiB / 64 KiB are used. */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 256K
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 64K
}
INCLUDE sections.ld
