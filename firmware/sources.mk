# The firmware's source lists that several builds share, named once. The top Makefile
# includes this file before the other fragments, so each may use these lists when it is read.
# A module added to the sensor mode goes here, and every build that links the sensor mode
# (the Linux board and its sanitised library, the in-process MAVLink board, the io library and
# tests, the MCU images, the PIL boards, the fuzz targets) takes it.

# the sensor mode's modules: the Bar30 driver, its health checks, the depth estimator, the
# thrust map
FW_IO_SRC := firmware/sensor/ms5837.c firmware/sensor/sensor_health.c \
             firmware/estimator/depth_est.c firmware/thrust/thrust_map.c
FW_IO_HDR := $(FW_IO_SRC:.c=.h)
FW_IO_INC := -Ifirmware/sensor -Ifirmware/estimator -Ifirmware/thrust

# the controller core every build that runs afsmc_step links: the step (afsmc.c), its
# configure-time half (afsmc_config.c: afsmc_configure, afsmc_reset) and the arithmetic
# (fixed.c); afsmc_internal.h is the private header the two halves share. (afsmc_batch.c,
# afsmc_step_n for host campaigns, is core.mk's alone.) The MCU images build afsmc_config.c
# for size (-Os: mcu.mk MCU_CONFIG_OPT, pil.mk PIL_CONFIG_OPT, io.mk), the step for speed.
FW_CORE_SRC := firmware/core/fixed.c firmware/core/afsmc.c firmware/core/afsmc_config.c
FW_CORE_HDR := firmware/core/afsmc_internal.h
