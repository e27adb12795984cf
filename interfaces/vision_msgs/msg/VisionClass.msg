# One entry of a label map: a numeric class id and its name.
uint16 class_id
string class_name
