// Messages: the one escaping rule for text from outside (error.h: quote, outside_text,
// library_message). Expected escapes are written out by hand; the "clean line" property is checked
// by fuzz::is_clean_line, which decodes independently of the library.
#include <gtest/gtest.h>

#include <shprobe/error.h>

#include <random>
#include <string>

#include "../fuzz/targets.h"

namespace shprobe {
namespace {

TEST(Escaping, ValidUtf8IsKeptAndQuotesAndBackslashesAreEscapedInQuotes) {
    EXPECT_EQ(quote("sky.hdr"), "\"sky.hdr\"");
    EXPECT_EQ(quote("café ☀ 😀 Ωmega"), "\"café ☀ 😀 Ωmega\"");
    EXPECT_EQ(quote("a\"b\\c"), "\"a\\\"b\\\\c\"");
    EXPECT_EQ(outside_text("café \"x\" \\y"), "café \"x\" \\y");
}

TEST(Escaping, ControlCharactersAreEscaped) {
    EXPECT_EQ(quote(std::string("\x1b[31mred\r\n\t\x7f", 12)), "\"\\x1b[31mred\\x0d\\x0a\\x09\\x7f\"");
    EXPECT_EQ(outside_text(std::string("a\0b", 3)), "a\\x00b");
    // C1 controls (U+009B is a terminal's one-byte CSI, U+0085 a line break).
    EXPECT_EQ(outside_text("\xc2\x9b" "2J \xc2\x85 \xc2\x80 \xc2\x9f \xc2\xa0"), "\\u009b2J \\u0085 \\u0080 \\u009f \xc2\xa0");
}

TEST(Escaping, SeparatorsBidiControlsAndByteOrderMarksAreEscaped) {
    EXPECT_EQ(outside_text("\xe2\x80\xa8|\xe2\x80\xa9"), "\\u2028|\\u2029");
    EXPECT_EQ(outside_text("txt.\xe2\x80\xae" "exe"), "txt.\\u202eexe");  // right-to-left override
    EXPECT_EQ(outside_text("\xe2\x80\xaa\xe2\x80\xab\xe2\x80\xac\xe2\x80\xad"), "\\u202a\\u202b\\u202c\\u202d");
    EXPECT_EQ(outside_text("\xe2\x81\xa6\xe2\x81\xa7\xe2\x81\xa8\xe2\x81\xa9"), "\\u2066\\u2067\\u2068\\u2069");
    EXPECT_EQ(outside_text("\xe2\x80\x8e\xe2\x80\x8f\xd8\x9c"), "\\u200e\\u200f\\u061c");
    EXPECT_EQ(outside_text("\xef\xbb\xbfname"), "\\ufeffname");
    // Their neighbours are ordinary characters.
    EXPECT_EQ(outside_text("\xe2\x80\x94\xe2\x80\xaf\xe2\x81\xa5"), "\xe2\x80\x94\xe2\x80\xaf\xe2\x81\xa5");
}

TEST(Escaping, BytesThatAreNotUtf8AreEscapedOneByOne) {
    EXPECT_EQ(outside_text("caf\xe9"), "caf\\xe9");                       // Latin-1
    EXPECT_EQ(outside_text("\x80 \xbf"), "\\x80 \\xbf");                  // lone continuation bytes
    EXPECT_EQ(outside_text("\xc0\xaf \xe0\x80\xaf"), "\\xc0\\xaf \\xe0\\x80\\xaf");  // overlong '/'
    EXPECT_EQ(outside_text("\xed\xa0\x80"), "\\xed\\xa0\\x80");          // a UTF-16 surrogate
    EXPECT_EQ(outside_text("\xf4\x90\x80\x80"), "\\xf4\\x90\\x80\\x80");  // above U+10FFFF
    EXPECT_EQ(outside_text("\xf5\xff\xfe"), "\\xf5\\xff\\xfe");
    EXPECT_EQ(outside_text("ok\xe2\x82"), "ok\\xe2\\x82");               // cut short at the end
    EXPECT_EQ(outside_text("\xe2\x82" "A"), "\\xe2\\x82A");               // cut short by an ASCII byte
    EXPECT_EQ(outside_text("\xf0\x9f\x98\x80"), "\xf0\x9f\x98\x80");      // U+1F600, the last plane's neighbour kept
}

TEST(Escaping, ALibraryMessageBecomesOneLine) {
    EXPECT_EQ(library_message("first\nsecond\r\n\nthird  \n\n"), "first; second; third");
    EXPECT_EQ(library_message("carriage\rreturn"), "carriage\\x0dreturn");
    EXPECT_EQ(library_message("\n\n"), "");
    EXPECT_EQ(library_message("Read error on scanline 10\n"), "Read error on scanline 10");
    // A name read from a file keeps its line break visible instead.
    EXPECT_EQ(outside_text("col\nor"), "col\\x0aor");
}

// Every byte string, quoted or not, becomes one clean line, and escaping escaped text changes
// nothing (a message may pass through outside_text again on its way to the terminal).
TEST(Escaping, AnyBytesGiveOneCleanLineAndEscapingIsIdempotent) {
    std::mt19937 random(20261214);
    std::uniform_int_distribution<int> length(0, 40), byte(0, 255), kind(0, 3);
    const std::string pieces[] = {"\xe2\x80\xae", "\xc2\x9b", "\xef\xbb\xbf", "\r\n", "\xf0\x9f\x98\x80", "é", "\\", "\""};
    for (int n = 0; n < 20000; ++n) {
        std::string s;
        for (int k = length(random); k > 0; --k) s += kind(random) == 0 ? pieces[static_cast<std::size_t>(byte(random)) % std::size(pieces)]
                                                                        : std::string(1, static_cast<char>(byte(random)));
        const std::string quoted = quote(s), text = outside_text(s), message = library_message(s);
        ASSERT_TRUE(fuzz::is_clean_line(quoted)) << quoted;
        ASSERT_TRUE(fuzz::is_clean_line(text)) << text;
        ASSERT_TRUE(fuzz::is_clean_line(message)) << message;
        ASSERT_EQ(outside_text(text), text);
        ASSERT_EQ(outside_text(quoted), quoted);
        ASSERT_EQ(library_message(quoted), quoted);
        ASSERT_EQ(library_message(message), message);
    }
}

// The checker the fuzz targets and the hostile corpus rely on refuses what it must.
TEST(Escaping, TheCleanLineCheckerRefusesEveryUncleanForm) {
    EXPECT_TRUE(fuzz::is_clean_line("shprobe: read: \"café.hdr\": ok 😀"));
    for (const std::string& bad : {std::string("a\nb"), std::string("\x1b[2J"), std::string("\x7f"), std::string("\xc2\x9b"), std::string("\xe2\x80\xae"),
                                  std::string("\xef\xbb\xbf"), std::string("\xff"), std::string("\xc0\xaf"), std::string("\xed\xa0\x80"),
                                  std::string("\xf4\x90\x80\x80"), std::string("\xe2\x82"), std::string(1, '\0')})
        EXPECT_FALSE(fuzz::is_clean_line(bad)) << outside_text(bad);
}

}  // namespace
}  // namespace shprobe
