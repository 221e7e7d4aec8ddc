/* the bouncing ball of tests/fmu_src/common/ball.h */
#include "ball.h"
