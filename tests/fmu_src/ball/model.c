/* the bouncing ball of tests/fmu_src/common/ball_cs.h */
#include "ball_cs.h"
