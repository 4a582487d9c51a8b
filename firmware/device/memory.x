/* QEMU mps2-an386: 4 MiB SSRAM1 for code at 0, 4 MiB SSRAM2/3 for data.
   The top megabyte of the code memory holds the sequence blob, written
   there apart from the program (QEMU: -device loader,file=BLOB,addr=0x300000;
   a board: the flash tool's binary download at that address), so one
   firmware build runs any blob. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 3M
  BLOB  : ORIGIN = 0x00300000, LENGTH = 1M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}

__lumped_blob_start = ORIGIN(BLOB);
__lumped_blob_end = ORIGIN(BLOB) + LENGTH(BLOB);
