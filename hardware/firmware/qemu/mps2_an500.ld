/* ARM MPS2 with the AN500 FPGA image (Cortex-M7), as QEMU 7.2's mps2-an500
 * maps it: ZBT SSRAM1 at 0x00000000 (4 MB, where -kernel loads the image and
 * the vector table sits at reset), ZBT SSRAM2/3 at 0x20000000 (4 MB).
 * "FLASH" is what a real part would keep in flash: code, constants and the
 * initial values of .data; "RAM" is .data, .bss and the stack. The sizes are
 * those of a small part (the figures arm-none-eabi-size reports are what
 * counts), well inside the board's 4 MB each. */
ENTRY(Reset_Handler)

MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 512K
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 128K
}

STACK_SIZE = 8K;

SECTIONS
{
    .text :
    {
        KEEP(*(.vectors))
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
        __init_array_start = .;
        KEEP(*(SORT(.init_array.*)))
        KEEP(*(.init_array))
        __init_array_end = .;
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH

    .data :
    {
        . = ALIGN(4);
        __data_start = .;
        *(.data .data.*)
        . = ALIGN(4);
        __data_end = .;
    } > RAM AT > FLASH
    __data_load = LOADADDR(.data);

    .bss (NOLOAD) :
    {
        . = ALIGN(4);
        __bss_start = .;
        *(.bss .bss.*)
        *(COMMON)
        . = ALIGN(4);
        __bss_end = .;
    } > RAM

    .stack (NOLOAD) :
    {
        . = ALIGN(8);
        . = . + STACK_SIZE;
        __stack_top = .;
    } > RAM

    /DISCARD/ : { *(.ARM.attributes) }
}
