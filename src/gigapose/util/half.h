#pragma once

// IEEE 754 binary16 <-> float32 conversion (round to nearest even), for compact feature storage.

#include <cstdint>

namespace gigapose {

uint16_t FloatToHalf(float value);
float HalfToFloat(uint16_t half);

}  // namespace gigapose
