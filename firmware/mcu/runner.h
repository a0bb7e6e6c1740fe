/* Entry point of the golden-vector runner (runner.c); main() lives in the I/O backend. */
#ifndef AFSMC_MCU_RUNNER_H
#define AFSMC_MCU_RUNNER_H

int runner_main(int argc, char **argv);

#endif
