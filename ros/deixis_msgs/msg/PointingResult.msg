# The answer to one pointing gesture: which object a person points at, and whether that is ambiguous
# (Cosgun, Trevor, Christensen 2015, "Did you Mean this Object?").
#
# header.stamp is when the gesture fired (the skeleton's clock), or when a request window closed
# without one; header.frame_id is the frame of ray_origin, ray_direction and every candidate position.

uint8 DECISION_NONE=0          # no candidate is close enough to the ray (or no gesture, no candidates)
uint8 DECISION_UNIQUE=1        # target_id is the object pointed at
uint8 DECISION_AMBIGUOUS=2     # several candidates fit: ask the question, answer on /deixis/answer

std_msgs/Header header
string person                  # the skeleton tracker's user id; empty without a gesture
string arm                     # "left" or "right"; empty without a gesture
uint8 decision                 # one of DECISION_*
string target_id               # the candidate pointed at when decision is DECISION_UNIQUE, else empty
Candidate[] candidates         # every candidate, best first
float64 probability_none       # the probability that no candidate is meant
string question                # the clarification question when ambiguous, else empty
string[] ambiguous_ids         # the candidates the question asks about
geometry_msgs/Point ray_origin         # the hand
geometry_msgs/Vector3 ray_direction    # unit vector of the pointing ray; zero when no ray was formed
bool final                     # true: the pose was fused over the whole hold, or an answer settled it;
                               # false: published while the arm is still up (trigger "fired")
bool answered                  # true: republished after the person answered the question
string request                 # the text of the request this gesture answers, empty if none
string note                    # why a gesture could not be scored, empty otherwise
