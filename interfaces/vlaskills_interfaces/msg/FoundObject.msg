# One located object (vlaskills FoundObject).
string label                      # the detector's label
string query                      # the query it answers
float64 score                     # detector confidence in [0, 1]
float64[4] bbox                   # pixels: x1, y1, x2, y2
uint32 mask_area                  # pixels in the mask
float64[2] mask_centroid          # pixels (u, v); NaN when the mask is empty
string mask_source                # the segmenter that made the mask ("box" after a fallback)
bool has_pose                     # whether pose holds a value
ObjectPose pose                   # camera optical frame
