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
