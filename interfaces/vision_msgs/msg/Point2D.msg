# A point in an image, in pixels (x to the right, y down).
float64 x
float64 y
