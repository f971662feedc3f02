"""Parser plugins: from what people say to programs and logical forms the robot can run."""
