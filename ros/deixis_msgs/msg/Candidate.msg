# One candidate object or point target of a pointing gesture, as deixis scored it.
# Positions are in the frame of the PointingResult's header.

string id                      # the candidate's id (as in the objects message or the targets file)
string label                   # its label, empty when it has none
float64 distance               # the error model's distance D (0: where the model expects the target);
                               # +inf when the candidate is behind the hand
float64 probability            # normalised likelihood exp(-D^2/2) among the candidates and "none"
geometry_msgs/Point position   # the candidate's point the model scored (a point target itself, the point
                               # of an object closest to the predicted direction); NaN when there is none
