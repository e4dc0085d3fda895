x >
