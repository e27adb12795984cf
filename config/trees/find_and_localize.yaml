name: find_and_localize
description: find the object, falling back from the learned segmenter to the depth one, then localize it
root:
  sequence:
    name: locate
    children:
      - selector:
          name: find, falling back
          children:
            - find_object: {name: "find (u2netp)"}
            - find_object: {name: "find (depth)", overrides: ["segmenter.backend=depth"]}
      - localize_pose: {name: localize}
