/* Sections shared by every QEMU Cortex-M image; the memory map comes from mem_<machine>.ld.
 * The controller (the core objects, built under .../core/, and the libgcc helpers they pull
 * in) is placed first and contiguous, between __ctrl_start and __ctrl_end, so the size report
 * and the instruction-count bench can tell controller code from runner code. */
ENTRY(Reset_Handler)

SECTIONS
{
    .vectors ORIGIN(FLASH) :
    {
        KEEP(*(.vectors))
    } > FLASH

    .ctrl : ALIGN(4)
    {
        __ctrl_start = .;
        */core/*.o(.text .text.* .rodata .rodata.*)
        *libgcc.a:*(.text .text.* .rodata .rodata.*)
        . = ALIGN(4);
        __ctrl_end = .;
    } > FLASH

    .text : ALIGN(4)
    {
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx : { *(.ARM.exidx*) } > FLASH

    .data : ALIGN(4)
    {
        __data_start = .;
        *(.data .data.*)
        . = ALIGN(4);
        __data_end = .;
    } > RAM AT > FLASH
    __data_load = LOADADDR(.data);

    .bss (NOLOAD) : ALIGN(4)
    {
        __bss_start = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        __bss_end = .;
    } > RAM

    .stack (NOLOAD) : ALIGN(8)
    {
        __stack_bottom = .;
        . = ORIGIN(RAM) + LENGTH(RAM);
        __stack_top = .;
    } > RAM

    /DISCARD/ : { *(.ARM.attributes.discard) }
}
