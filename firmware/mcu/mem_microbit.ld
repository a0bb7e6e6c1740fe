/* BBC micro:bit (nRF51822, Cortex-M0) under QEMU: 256 KiB flash at 0, 16 KiB RAM at
 * 0x20000000. Runs the cortex-m0plus images (same ARMv6-M instruction set). */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 256K
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 16K
}
INCLUDE sections.ld
