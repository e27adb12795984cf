# One class hypothesis: the class (a label or id as text) and its score in [0, 1].
string class_id
float64 score
