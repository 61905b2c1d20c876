"""The card spring's progress bar into a pipe or a file: a few lines, not one a step."""

from debspring import card_spring, load_scene


def test_progress_into_a_file_is_a_few_lines_and_ends_where_the_run_ended(capsys):
    result = card_spring(load_scene("quick").replace(deck={"n_cards": 1}), progress=True)
    err = capsys.readouterr().err            # captured: not a terminal
    draws = [line for line in err.replace("\r", "\n").splitlines() if "card spring" in line]
    # each world step redrew the bar before (the default scene: 1016 draws, 60 kB of log);
    # now the first and the last, and one every PIPE_INTERVAL s between (2 draws, 117 B)
    assert 2 <= len(draws) <= 6, draws
    reached = result.times[-1] - result.cards[0].release_time
    assert f"{reached:.3f}/" in draws[-1]
